//! Tiny hand-made part-labelled objects shared by the tests of the readers and the writer.

use std::path::{Path, PathBuf};

use langshape_geometry::Mesh;
use langshape_schema::category_by_name;

use crate::tree::{TreeObject, write_shapenet_tree};

/// A tetrahedron offset by `dx` along x.
fn tetra(dx: f32) -> Mesh {
    Mesh::new(
        vec![
            [dx, 0.0, 0.0],
            [dx + 1.0, 0.0, 0.0],
            [dx, 1.0, 0.0],
            [dx, 0.0, 1.0],
        ],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
}

fn points(n: usize, labels: &[u8]) -> (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<u8>) {
    let pts = (0..n)
        .map(|i| [i as f64 * 0.125, -0.5 + i as f64 * 0.0625, 0.333333])
        .collect();
    let normals = (0..n).map(|_| [0.0, 0.0, 1.0]).collect();
    let l = (0..n).map(|i| labels[i % labels.len()]).collect();
    (pts, normals, l)
}

/// A mug (handle tetrahedron + body tetrahedron), a chair (one tetrahedron, one face per part)
/// and a lamp using both of its `base` labels.
pub fn objects() -> Vec<TreeObject> {
    let mug = category_by_name("mug").unwrap();
    let chair = category_by_name("chair").unwrap();
    let lamp = category_by_name("lamp").unwrap();
    let mut mug_mesh = tetra(0.0);
    mug_mesh.append(&tetra(3.0));
    let (p, n, l) = points(6, &[1, 2]);
    let mug_obj = TreeObject {
        category: mug,
        model_id: "mug_a".into(),
        mesh: mug_mesh,
        face_labels_local: vec![1, 1, 1, 1, 2, 2, 2, 2],
        points_v0: p,
        normals_v0: n,
        point_labels_local: l,
        split: "train".into(),
    };
    let (p, n, l) = points(8, &[1, 2, 3, 4]);
    let chair_obj = TreeObject {
        category: chair,
        model_id: "chair_b".into(),
        mesh: tetra(0.0),
        face_labels_local: vec![1, 2, 3, 4],
        points_v0: p,
        normals_v0: n,
        point_labels_local: l,
        split: "val".into(),
    };
    let (p, n, l) = points(4, &[1, 2, 3, 4]);
    let lamp_obj = TreeObject {
        category: lamp,
        model_id: "lamp_c".into(),
        mesh: tetra(-2.0),
        face_labels_local: vec![1, 3, 2, 4],
        points_v0: p,
        normals_v0: n,
        point_labels_local: l,
        split: "test".into(),
    };
    vec![lamp_obj, mug_obj, chair_obj]
}

/// Writes [`objects`] under `root`.
pub fn write_tree(root: &Path) {
    write_shapenet_tree(root, &objects()).unwrap();
}

pub fn mug_mesh_path(root: &Path) -> PathBuf {
    root.join("core/03797390/mug_a/models/model_normalized.obj")
}

/// Every file under `dir`, sorted, with its bytes.
pub fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let bytes = std::fs::read(&p).unwrap();
                out.push((p.strip_prefix(dir).unwrap().to_path_buf(), bytes));
            }
        }
    }
    out.sort();
    out
}
