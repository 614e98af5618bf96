//! Writing part-labelled objects as a ShapeNet tree, in exactly the layouts the readers of
//! [`crate::shapenet`] read, so that generated data go through the real readers:
//!
//! ```text
//! root/core/<synset>/<model_id>/models/model_normalized.obj   one `g <part>` group per run
//! root/gt/<synset>/<model_id>.faces                           LOCAL label per face line
//! root/part/synsetoffset2category.txt                         all 16 categories
//! root/part/<synset>/points/<model_id>.pts                    x y z ({:.6})
//! root/part/<synset>/points_label/<model_id>.seg              LOCAL label per line
//! root/part/train_test_split/shuffled_{train,val,test}_file_list.json
//! root/part_normal/synsetoffset2category.txt
//! root/part_normal/<synset>/<model_id>.txt                    x y z nx ny nz GLOBAL label
//! root/part_normal/train_test_split/shuffled_{train,val,test}_file_list.json
//! ```
//!
//! `root/gt` is the sibling of `root/core`, which is how [`crate::shapenet::scan`] finds it.
//! The OBJ's groups are named after the parts (a new `g` line wherever the part name changes),
//! so a written OBJ is also a mesh-folder input needing only a `category` in `parts.toml`.
//! Everything is checked before the first file is written, and the bytes depend only on the
//! objects (sorted by synset and id, fixed float formatting), whatever their order. Existing
//! files are overwritten; stale files from another object set are not removed.

use std::io::{BufWriter, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};

use langshape_geometry::Mesh;
use langshape_schema::{CATEGORIES, Category};

use crate::error::{SourceError, check_model_id};
use crate::obj::{create_parent, write_obj};
use crate::shapenet::{GT_DIR, SPLIT_DIR, SPLITS, SYNSET_OFFSET_FILE, split_file_name};

/// One object to write.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeObject {
    /// Its category (which decides the synset folders).
    pub category: &'static Category,
    /// A plain file name, unique within the category.
    pub model_id: String,
    /// In the ShapeNetCore v2 frame.
    pub mesh: Mesh,
    /// LOCAL label (1..k) of every face of `mesh`.
    pub face_labels_local: Vec<u8>,
    /// The part points, in the v0 frame (also written to the `_normal` variant).
    pub points_v0: Vec<[f64; 3]>,
    /// A normal per point, for the `_normal` variant.
    pub normals_v0: Vec<[f64; 3]>,
    /// LOCAL label (1..k) of every point.
    pub point_labels_local: Vec<u8>,
    /// `train`, `val` or `test`.
    pub split: String,
}

/// Where each file of one object goes.
struct Paths {
    mesh: PathBuf,
    gt: PathBuf,
    pts: PathBuf,
    seg: PathBuf,
    normal: PathBuf,
}

fn paths(root: &Path, o: &TreeObject) -> Paths {
    let (s, id) = (o.category.synset, o.model_id.as_str());
    Paths {
        mesh: root
            .join("core")
            .join(s)
            .join(id)
            .join("models")
            .join("model_normalized.obj"),
        gt: root.join(GT_DIR).join(s).join(format!("{id}.faces")),
        pts: root
            .join("part")
            .join(s)
            .join("points")
            .join(format!("{id}.pts")),
        seg: root
            .join("part")
            .join(s)
            .join("points_label")
            .join(format!("{id}.seg")),
        normal: root.join("part_normal").join(s).join(format!("{id}.txt")),
    }
}

fn check_labels(path: &Path, labels: &[u8], category: &Category) -> Result<(), SourceError> {
    let k = category.num_parts();
    match labels.iter().position(|&l| l == 0 || l as usize > k) {
        Some(i) => Err(SourceError::LabelOutOfRange {
            path: path.to_path_buf(),
            line: Some(i + 1),
            label: labels[i] as i64,
            category: category.name,
            min: 1,
            max: k as u32,
        }),
        None => Ok(()),
    }
}

fn check(root: &Path, o: &TreeObject) -> Result<(), SourceError> {
    let p = paths(root, o);
    if let Err(reason) = check_model_id(&o.model_id) {
        return Err(SourceError::BadModelId {
            path: root.join("core").join(o.category.synset),
            model_id: o.model_id.clone(),
            reason,
        });
    }
    let bad = |path: &Path, reason: String| SourceError::BadTreeObject {
        path: path.to_path_buf(),
        reason,
    };
    o.mesh
        .validate()
        .map_err(|source| SourceError::MeshInvalid {
            path: p.mesh.clone(),
            line: None,
            source,
        })?;
    if o.face_labels_local.len() != o.mesh.triangles.len() {
        return Err(bad(
            &p.gt,
            format!(
                "{} face labels for {} faces",
                o.face_labels_local.len(),
                o.mesh.triangles.len()
            ),
        ));
    }
    check_labels(&p.gt, &o.face_labels_local, o.category)?;
    if o.points_v0.is_empty() {
        return Err(bad(&p.pts, "no points".to_string()));
    }
    if o.point_labels_local.len() != o.points_v0.len() || o.normals_v0.len() != o.points_v0.len() {
        return Err(bad(
            &p.seg,
            format!(
                "{} points, {} normals and {} point labels: they must be as many",
                o.points_v0.len(),
                o.normals_v0.len(),
                o.point_labels_local.len()
            ),
        ));
    }
    check_labels(&p.seg, &o.point_labels_local, o.category)?;
    let finite = |v: &[[f64; 3]]| v.iter().flatten().all(|c| c.is_finite());
    if !finite(&o.points_v0) || !finite(&o.normals_v0) {
        return Err(bad(
            &p.normal,
            "a point or normal is not finite".to_string(),
        ));
    }
    if !SPLITS.contains(&o.split.as_str()) {
        return Err(bad(
            &p.pts,
            format!("split `{}` is not one of train, val, test", o.split),
        ));
    }
    Ok(())
}

/// Runs of faces with the same part NAME, as OBJ groups.
fn part_groups(o: &TreeObject) -> Vec<(&'static str, Range<usize>)> {
    let mut out: Vec<(&'static str, Range<usize>)> = Vec::new();
    for (i, &l) in o.face_labels_local.iter().enumerate() {
        // Labels were checked to lie in 1..=k.
        let name = o.category.parts[(l - 1) as usize];
        match out.last_mut() {
            Some((n, r)) if *n == name => r.end = i + 1,
            _ => out.push((name, i..i + 1)),
        }
    }
    out
}

/// Creates `path` and fills it through a buffered writer.
fn write_file(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<(), SourceError> {
    create_parent(path)?;
    let file = std::fs::File::create(path).map_err(|e| SourceError::io(path, e))?;
    let mut w = BufWriter::with_capacity(1 << 16, file);
    fill(&mut w)
        .and_then(|()| w.flush())
        .map_err(|e| SourceError::io(path, e))
}

/// What the split lists need of an object; kept instead of the object so a streamed tree
/// holds a few bytes per object, not its mesh.
struct IndexEntry {
    synset: &'static str,
    model_id: String,
    split: String,
}

/// Writes `synsetoffset2category.txt` (ShapeNet's own order: by synset) and the split lists
/// (`entries` sorted by synset and id).
fn write_part_index(dir: &Path, entries: &[IndexEntry]) -> Result<(), SourceError> {
    write_file(&dir.join(SYNSET_OFFSET_FILE), |w| {
        for c in &CATEGORIES {
            writeln!(w, "{}\t{}", c.shapenet_name, c.synset)?;
        }
        Ok(())
    })?;
    for split in SPLITS {
        let list: Vec<String> = entries
            .iter()
            .filter(|o| o.split == split)
            .map(|o| format!("shape_data/{}/{}", o.synset, o.model_id))
            .collect();
        let path = dir.join(SPLIT_DIR).join(split_file_name(split));
        let json = serde_json::to_string(&list).map_err(|e| SourceError::BadSplit {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        write_file(&path, |w| w.write_all(json.as_bytes()))?;
    }
    Ok(())
}

/// The per-object files of `o` (mesh, ground truth, part points and labels, `_normal`).
fn write_object_files(root: &Path, o: &TreeObject) -> Result<(), SourceError> {
    let p = paths(root, o);
    write_obj(&p.mesh, &o.mesh, &part_groups(o))?;
    write_file(&p.gt, |w| {
        for l in &o.face_labels_local {
            writeln!(w, "{l}")?;
        }
        Ok(())
    })?;
    write_file(&p.pts, |w| {
        for q in &o.points_v0 {
            writeln!(w, "{:.6} {:.6} {:.6}", q[0], q[1], q[2])?;
        }
        Ok(())
    })?;
    write_file(&p.seg, |w| {
        for l in &o.point_labels_local {
            writeln!(w, "{l}")?;
        }
        Ok(())
    })?;
    write_file(&p.normal, |w| {
        for ((q, n), &l) in o
            .points_v0
            .iter()
            .zip(&o.normals_v0)
            .zip(&o.point_labels_local)
        {
            // The published files write the global label as a float (`36.000000`).
            let global = f64::from(o.category.first_label + l - 1);
            writeln!(
                w,
                "{:.6} {:.6} {:.6} {:.6} {:.6} {:.6} {global:.6}",
                q[0], q[1], q[2], n[0], n[1], n[2]
            )?;
        }
        Ok(())
    })
}

fn entry(o: &TreeObject) -> IndexEntry {
    IndexEntry {
        synset: o.category.synset,
        model_id: o.model_id.clone(),
        split: o.split.clone(),
    }
}

fn write_indices(root: &Path, mut entries: Vec<IndexEntry>) -> Result<(), SourceError> {
    entries.sort_by(|a, b| (a.synset, &a.model_id).cmp(&(b.synset, &b.model_id)));
    write_part_index(&root.join("part"), &entries)?;
    write_part_index(&root.join("part_normal"), &entries)
}

/// Writes `objects` under `root` (layout in the module doc).
pub fn write_shapenet_tree(root: &Path, objects: &[TreeObject]) -> Result<(), SourceError> {
    let mut sorted: Vec<&TreeObject> = objects.iter().collect();
    sorted.sort_by(|a, b| (a.category.synset, &a.model_id).cmp(&(b.category.synset, &b.model_id)));
    for (i, o) in sorted.iter().enumerate() {
        check(root, o)?;
        if i > 0
            && let Some(prev) = sorted.get(i - 1)
            && prev.category.synset == o.category.synset
            && prev.model_id == o.model_id
        {
            let path = paths(root, o).mesh;
            return Err(SourceError::DuplicateModelId {
                object_id: format!("{}/{}", o.category.synset, o.model_id),
                other: path.clone(),
                path,
            });
        }
    }

    for o in &sorted {
        write_object_files(root, o)?;
    }
    write_indices(root, sorted.iter().map(|o| entry(o)).collect())
}

/// Writes a tree one object at a time, keeping only each object's id and split, so a
/// generated tree of any size needs the memory of one object (the same bytes as
/// [`write_shapenet_tree`] of all of them). Each object is checked before its files are
/// written; an error leaves the objects written so far (write into a temp folder).
pub struct TreeWriter {
    root: PathBuf,
    entries: Vec<IndexEntry>,
    seen: std::collections::BTreeSet<(&'static str, String)>,
}

impl TreeWriter {
    /// A writer of a tree under `root`; nothing is written before [`Self::add`].
    pub fn new(root: &Path) -> Self {
        Self {
            root: root.to_path_buf(),
            entries: Vec::new(),
            seen: std::collections::BTreeSet::new(),
        }
    }

    /// Checks and writes one object's files.
    pub fn add(&mut self, o: &TreeObject) -> Result<(), SourceError> {
        check(&self.root, o)?;
        if !self.seen.insert((o.category.synset, o.model_id.clone())) {
            let path = paths(&self.root, o).mesh;
            return Err(SourceError::DuplicateModelId {
                object_id: format!("{}/{}", o.category.synset, o.model_id),
                other: path.clone(),
                path,
            });
        }
        write_object_files(&self.root, o)?;
        self.entries.push(entry(o));
        Ok(())
    }

    /// Writes the category index and split lists of every object added.
    pub fn finish(self) -> Result<(), SourceError> {
        write_indices(&self.root, self.entries)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapenet::{Annotation, PartVariant, ShapeNetLayout, SourceKind, load, scan};
    use crate::test_fixtures::{objects, snapshot, write_tree};
    use crate::{ReadOptions, read_obj};

    fn layout(root: &Path, variant: PartVariant) -> ShapeNetLayout {
        ShapeNetLayout {
            core_root: root.join("core"),
            part_root: root.join(match variant {
                PartVariant::V0 => "part",
                PartVariant::Normal => "part_normal",
            }),
            variant,
        }
    }

    fn global(o: &TreeObject, local: &[u8]) -> Vec<u8> {
        local
            .iter()
            .map(|&l| o.category.global_label(l).unwrap())
            .collect()
    }

    #[test]
    fn round_trip_both_variants() {
        let dir = tempfile::tempdir().unwrap();
        write_tree(dir.path());
        let mut expected = objects();
        expected.sort_by(|a, b| a.category.synset.cmp(b.category.synset));
        for variant in [PartVariant::V0, PartVariant::Normal] {
            let s = scan(&layout(dir.path(), variant), None).unwrap();
            assert!(s.issues.is_empty(), "{:?}", s.issues);
            let ids: Vec<&str> = s.objects.iter().map(|o| o.object_id.as_str()).collect();
            assert_eq!(
                ids,
                ["03001627/chair_b", "03636649/lamp_c", "03797390/mug_a"]
            );
            for (src, want) in s.objects.iter().zip(&expected) {
                assert_eq!(src.category, want.category);
                assert_eq!(src.split.as_deref(), Some(want.split.as_str()));
                assert!(src.ground_truth_path.is_some());
                match variant {
                    PartVariant::V0 => {
                        assert_eq!(src.kind, SourceKind::ShapeNetV0);
                        assert!(src.labels_path.is_some());
                    }
                    PartVariant::Normal => {
                        assert_eq!(src.kind, SourceKind::ShapeNetNormal);
                        assert!(src.labels_path.is_none());
                    }
                }
                let got = load(src, &ReadOptions::default()).unwrap();
                // Vertices come back in first-use order: compare the corners of each face.
                let corners = |m: &Mesh| -> Vec<[[f32; 3]; 3]> {
                    m.triangles
                        .iter()
                        .map(|t| t.map(|i| m.vertices[i as usize]))
                        .collect()
                };
                assert_eq!(corners(&got.mesh), corners(&want.mesh));
                assert_eq!(got.mesh.vertices.len(), want.mesh.vertices.len());
                assert_eq!(
                    got.clean.degenerate_removed + got.clean.duplicates_removed,
                    0
                );
                let want_faces = global(want, &want.face_labels_local);
                assert_eq!(got.ground_truth_faces.as_ref(), Some(&want_faces));
                let Annotation::Points { points, labels } = &got.annotation else {
                    panic!("points expected");
                };
                assert_eq!(labels, &global(want, &want.point_labels_local));
                for (a, b) in points.iter().zip(&want.points_v0) {
                    for k in 0..3 {
                        assert!((a[k] - b[k]).abs() < 1e-6, "{a:?} {b:?}");
                    }
                }
                assert_eq!(got.point_normals.is_some(), variant == PartVariant::Normal);
            }
        }
        // The lamp's canopy (local 3) shares the group `base` with local 1 in the OBJ.
        let lamp = read_obj(
            &dir.path()
                .join("core/03636649/lamp_c/models/model_normalized.obj"),
            &ReadOptions::default(),
        )
        .unwrap();
        let names: Vec<&str> = lamp.groups.iter().map(|g| g.name.as_str()).collect();
        assert_eq!(names, ["base", "shade", "tube"]);
    }

    #[test]
    fn written_obj_is_a_mesh_folder_input() {
        let tree = tempfile::tempdir().unwrap();
        write_tree(tree.path());
        let folder = tempfile::tempdir().unwrap();
        std::fs::copy(
            crate::test_fixtures::mug_mesh_path(tree.path()),
            folder.path().join("mug_a.obj"),
        )
        .unwrap();
        std::fs::write(
            folder.path().join("parts.toml"),
            "[default]\ncategory = \"mug\"\n",
        )
        .unwrap();
        let s = crate::scan_mesh_folder(folder.path()).unwrap();
        assert!(s.issues.is_empty(), "{:?}", s.issues);
        let got = load(&s.objects[0], &ReadOptions::default()).unwrap();
        let mug = objects()
            .into_iter()
            .find(|o| o.model_id == "mug_a")
            .unwrap();
        assert_eq!(
            got.annotation,
            Annotation::FaceLabels(global(&mug, &mug.face_labels_local))
        );
    }

    #[test]
    fn streamed_writer_writes_the_same_bytes_and_rejects_duplicates() {
        let a = tempfile::tempdir().unwrap();
        let b = tempfile::tempdir().unwrap();
        let objs = objects();
        write_shapenet_tree(a.path(), &objs).unwrap();
        let mut w = TreeWriter::new(b.path());
        for o in objs.iter().rev() {
            w.add(o).unwrap();
        }
        w.finish().unwrap();
        assert_eq!(snapshot(a.path()), snapshot(b.path()));
        let c = tempfile::tempdir().unwrap();
        let mut w = TreeWriter::new(c.path());
        w.add(&objs[0]).unwrap();
        let e = w.add(&objs[0]).unwrap_err();
        assert!(e.to_string().contains(&objs[0].model_id), "{e}");
    }

    #[test]
    fn bytes_do_not_depend_on_input_order() {
        let a = tempfile::tempdir().unwrap();
        let b = tempfile::tempdir().unwrap();
        let objs = objects();
        write_shapenet_tree(a.path(), &objs).unwrap();
        let mut rev = objs.clone();
        rev.reverse();
        write_shapenet_tree(b.path(), &rev).unwrap();
        let (sa, sb) = (snapshot(a.path()), snapshot(b.path()));
        assert_eq!(sa, sb);
        let offset =
            std::fs::read_to_string(a.path().join("part/synsetoffset2category.txt")).unwrap();
        assert_eq!(offset.lines().count(), 16);
        assert!(offset.starts_with("Airplane\t02691156\nBag\t02773838\n"));
        let train = std::fs::read_to_string(
            a.path()
                .join("part/train_test_split/shuffled_train_file_list.json"),
        )
        .unwrap();
        assert_eq!(train, r#"["shape_data/03797390/mug_a"]"#);
        let normal =
            std::fs::read_to_string(a.path().join("part_normal/03797390/mug_a.txt")).unwrap();
        assert!(
            normal
                .starts_with("0.000000 -0.500000 0.333333 0.000000 0.000000 1.000000 36.000000\n"),
            "{normal}"
        );
    }

    #[test]
    fn refuses_inconsistent_objects_before_writing() {
        let dir = tempfile::tempdir().unwrap();
        let mut objs = objects();
        objs[1].point_labels_local[0] = 3;
        let e = write_shapenet_tree(dir.path(), &objs).unwrap_err();
        assert!(
            matches!(e, SourceError::LabelOutOfRange { label: 3, .. }),
            "{e}"
        );
        assert!(
            e.path().ends_with("part/03797390/points_label/mug_a.seg"),
            "{e}"
        );
        assert!(
            std::fs::read_dir(dir.path()).unwrap().next().is_none(),
            "nothing written"
        );

        let mut objs = objects();
        objs[1].model_id = "../escape".into();
        let e = write_shapenet_tree(dir.path(), &objs).unwrap_err();
        assert!(matches!(e, SourceError::BadModelId { .. }), "{e}");

        let mut objs = objects();
        let dup = objs[1].clone();
        objs.push(dup);
        let e = write_shapenet_tree(dir.path(), &objs).unwrap_err();
        assert!(matches!(e, SourceError::DuplicateModelId { .. }), "{e}");

        let mut objs = objects();
        objs[0].face_labels_local.pop();
        assert!(write_shapenet_tree(dir.path(), &objs).is_err());
        let mut objs = objects();
        objs[0].split = "holdout".into();
        assert!(write_shapenet_tree(dir.path(), &objs).is_err());
        let mut objs = objects();
        objs[0].mesh.vertices[0][0] = f32::NAN;
        let e = write_shapenet_tree(dir.path(), &objs).unwrap_err();
        assert!(matches!(e, SourceError::MeshInvalid { .. }), "{e}");
        assert!(
            std::fs::read_dir(dir.path()).unwrap().next().is_none(),
            "nothing written"
        );
    }
}
