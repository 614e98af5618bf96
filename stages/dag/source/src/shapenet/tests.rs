//! Scanning and loading ShapeNet trees written by the tests: both part variants, ground truth,
//! and every per-object and whole-source error.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use super::*;
use crate::test_fixtures::{mug_mesh_path, write_tree};
use langshape_geometry::MeshError;

fn v0(root: &Path) -> ShapeNetLayout {
    ShapeNetLayout {
        core_root: root.join("core"),
        part_root: root.join("part"),
        variant: PartVariant::V0,
    }
}

fn mug(root: &Path, variant: PartVariant) -> ObjectSource {
    let layout = ShapeNetLayout {
        part_root: root.join(if variant == PartVariant::V0 {
            "part"
        } else {
            "part_normal"
        }),
        variant,
        ..v0(root)
    };
    let s = scan(&layout, Some(&["mug"])).unwrap();
    assert!(s.issues.is_empty(), "{:?}", s.issues);
    s.objects.into_iter().next().unwrap()
}

fn load_err(obj: &ObjectSource) -> SourceError {
    load(obj, &ReadOptions::default()).unwrap_err()
}

/// Replaces the first line starting with `prefix` of a file.
fn edit_line(path: &Path, prefix: &str, new: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut done = false;
    let out: Vec<String> = text
        .lines()
        .map(|l| {
            if !done && l.starts_with(prefix) {
                done = true;
                new.to_string()
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(done);
    std::fs::write(path, out.join("\n") + "\n").unwrap();
}

#[test]
fn broken_meshes_fail_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    write_tree(dir.path());
    let obj = mug(dir.path(), PartVariant::V0);
    let mesh = mug_mesh_path(dir.path());
    let good = std::fs::read(&mesh).unwrap();

    // Cut in the middle of the last face line.
    std::fs::write(&mesh, &good[..good.len() - 3]).unwrap();
    let e = load_err(&obj);
    assert!(matches!(e, SourceError::ObjTruncated { .. }), "{e}");
    assert_eq!(e.path(), mesh);
    assert!(e.to_string().contains("model_normalized.obj"), "{e}");

    for (bad, what) in [
        ("v nan 0 0", "NaN"),
        ("v 0 inf 0", "inf"),
        ("v 0 0 -inf", "-inf"),
    ] {
        std::fs::write(&mesh, &good).unwrap();
        edit_line(&mesh, "v ", bad);
        let e = load_err(&obj);
        assert!(
            matches!(
                e,
                SourceError::MeshInvalid {
                    line: Some(1),
                    source: MeshError::NonFiniteVertex { index: 0, .. },
                    ..
                }
            ),
            "{what}: {e}"
        );
        assert_eq!(e.path(), mesh);
    }

    std::fs::write(&mesh, &good).unwrap();
    edit_line(&mesh, "f ", "f 1 2 999");
    let e = load_err(&obj);
    assert!(
        matches!(
            e,
            SourceError::MeshInvalid {
                source: MeshError::IndexOutOfRange {
                    vertex: 998,
                    count: 8,
                    ..
                },
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(e.path(), mesh);

    // Every face degenerate.
    std::fs::write(&mesh, "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n").unwrap();
    let e = load_err(&obj);
    assert!(
        matches!(
            e,
            SourceError::MeshInvalid {
                source: MeshError::AllDegenerate,
                ..
            }
        ),
        "{e}"
    );

    // Too large for the options.
    std::fs::write(&mesh, &good).unwrap();
    let opts = ReadOptions {
        max_triangles: 4,
        ..Default::default()
    };
    let e = load(&obj, &opts).unwrap_err();
    assert!(
        matches!(e, SourceError::MeshTooLarge { triangles: 8, .. }),
        "{e}"
    );
    assert!(load(&obj, &ReadOptions::default()).is_ok());
}

#[test]
fn broken_annotations_fail_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    write_tree(dir.path());
    let obj = mug(dir.path(), PartVariant::V0);
    let seg = obj.labels_path.clone().unwrap();
    let pts = obj.points_path.clone();
    let good_seg = std::fs::read_to_string(&seg).unwrap();
    let good_pts = std::fs::read_to_string(&pts).unwrap();

    // One label short.
    let short: String = good_seg.lines().skip(1).map(|l| format!("{l}\n")).collect();
    std::fs::write(&seg, short).unwrap();
    let e = load_err(&obj);
    assert!(
        matches!(
            e,
            SourceError::LengthMismatch {
                items: 6,
                labels: 5,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(e.path(), seg);
    assert!(e.to_string().contains("mug_a.pts"), "{e}");

    // Mugs have labels 1..=2.
    for bad in ["3", "0", "-1", "300"] {
        std::fs::write(&seg, &good_seg).unwrap();
        edit_line(&seg, "", bad);
        let e = load_err(&obj);
        assert!(
            matches!(
                e,
                SourceError::LabelOutOfRange {
                    line: Some(1),
                    min: 1,
                    max: 2,
                    ..
                }
            ),
            "{bad}: {e}"
        );
        assert_eq!(e.path(), seg);
    }
    std::fs::write(&seg, &good_seg).unwrap();
    edit_line(&seg, "", "one");
    let e = load_err(&obj);
    assert!(matches!(e, SourceError::SegParse { line: 1, .. }), "{e}");
    std::fs::write(&seg, "").unwrap();
    assert!(matches!(
        load_err(&obj),
        SourceError::EmptyAnnotation { .. }
    ));
    std::fs::write(&seg, &good_seg).unwrap();

    for bad in ["0.1 0.2", "0.1 0.2 x", "0.1 0.2 0.3 0.4", "nan 0 0"] {
        std::fs::write(&pts, &good_pts).unwrap();
        edit_line(&pts, "", bad);
        let e = load_err(&obj);
        assert!(
            matches!(e, SourceError::PtsParse { line: 1, .. }),
            "{bad}: {e}"
        );
        assert_eq!(e.path(), pts);
    }
    std::fs::write(&pts, &good_pts).unwrap();

    // Ground truth of the wrong length.
    let gt = obj.ground_truth_path.clone().unwrap();
    let good_gt = std::fs::read(&gt).unwrap();
    std::fs::write(&gt, "1\n2\n").unwrap();
    let e = load_err(&obj);
    assert!(
        matches!(
            e,
            SourceError::LengthMismatch {
                items: 8,
                labels: 2,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(e.path(), gt);
    std::fs::write(&gt, good_gt).unwrap();

    // Normal variant: a label of another category, a non-integer label.
    let normal = mug(dir.path(), PartVariant::Normal);
    let txt = normal.points_path.clone();
    edit_line(&txt, "", "0 0 0 0 0 1 12.000000");
    let e = load_err(&normal);
    assert!(
        matches!(
            e,
            SourceError::LabelOutOfRange {
                label: 12,
                min: 36,
                max: 37,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(e.path(), txt);
    edit_line(&txt, "", "0 0 0 0 0 1 36.5");
    assert!(matches!(
        load_err(&normal),
        SourceError::PtsParse { line: 1, .. }
    ));
}

#[test]
fn scan_records_issues_and_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    write_tree(root);
    let part = root.join("part");
    let mug_points = part.join("03797390/points");
    // Not plain names.
    std::fs::copy(mug_points.join("mug_a.pts"), mug_points.join("a..b.pts")).unwrap();
    std::fs::copy(mug_points.join("mug_a.pts"), mug_points.join("._mug_a.pts")).unwrap();
    // An unknown synset, listed and as a folder.
    let mut offset = std::fs::read_to_string(part.join(SYNSET_OFFSET_FILE)).unwrap();
    offset.push_str("Teapot\t99999999\ngarbage\n");
    std::fs::write(part.join(SYNSET_OFFSET_FILE), offset).unwrap();
    std::fs::create_dir_all(part.join("88888888/points")).unwrap();
    // The chair loses its mesh.
    std::fs::remove_file(root.join("core/03001627/chair_b/models/model_normalized.obj")).unwrap();

    let s = scan(&v0(root), None).unwrap();
    let ids: Vec<&str> = s.objects.iter().map(|o| o.object_id.as_str()).collect();
    assert_eq!(ids, ["03636649/lamp_c", "03797390/mug_a"]);
    let find = |pred: &dyn Fn(&ScanIssue) -> bool| s.issues.iter().any(pred);
    assert!(find(
        &|i| matches!(&i.error, SourceError::BadModelId { model_id, .. } if model_id == "a..b")
    ));
    assert!(find(
        &|i| matches!(&i.error, SourceError::BadModelId { model_id, .. } if model_id == "._mug_a")
    ));
    assert!(find(
        &|i| matches!(&i.error, SourceError::UnknownSynset { synset, .. } if synset == "99999999")
    ));
    assert!(find(
        &|i| matches!(&i.error, SourceError::UnknownSynset { synset, path } if synset == "88888888" && path.ends_with("part/88888888"))
    ));
    assert!(find(&|i| matches!(
        i.error,
        SourceError::BadSynsetOffset { line: 18, .. }
    )));
    assert!(find(&|i| i.object_id.as_deref()
        == Some("03001627/chair_b")
        && matches!(
            &i.error,
            SourceError::MissingFile { what: "mesh", .. }
        )
        && i.path.ends_with("chair_b/models/model_normalized.obj")));
    assert_eq!(s.issues.len(), 6, "{:#?}", s.issues);
    for i in &s.issues {
        assert_eq!(i.path, i.error.path());
    }

    // A missing label file is an issue of that object only.
    std::fs::remove_file(part.join("03797390/points_label/mug_a.seg")).unwrap();
    let s = scan(&v0(root), Some(&["mug", "Lamp"])).unwrap();
    assert_eq!(s.objects.len(), 1);
    assert!(
        s.issues
            .iter()
            .any(|i| i.object_id.as_deref() == Some("03797390/mug_a"))
    );
}

#[test]
fn whole_source_errors_name_the_manifest_key() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    write_tree(root);
    let mut layout = v0(root);
    layout.part_root = root.join("nope");
    let e = scan(&layout, None).unwrap_err();
    assert!(
        matches!(
            e,
            SourceError::RootMissing {
                key: "source.part_root",
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("source.part_root"));
    let mut layout = v0(root);
    layout.core_root = root.join("nope");
    let e = scan(&layout, None).unwrap_err();
    assert!(e.to_string().contains("source.core_root"), "{e}");

    let e = scan(&v0(root), Some(&["teapot"])).unwrap_err();
    assert!(matches!(e, SourceError::UnknownCategory { .. }), "{e}");

    let split = root.join("part/train_test_split/shuffled_val_file_list.json");
    std::fs::write(&split, "{\"a\": 1}").unwrap();
    let e = scan(&v0(root), None).unwrap_err();
    assert!(matches!(e, SourceError::BadSplit { .. }), "{e}");
    assert_eq!(e.path(), split);
    std::fs::write(&split, "[\"nodelimiter\"]").unwrap();
    assert!(matches!(
        scan(&v0(root), None),
        Err(SourceError::BadSplit { .. })
    ));
    std::fs::remove_file(&split).unwrap();
    let s = scan(&v0(root), None).unwrap();
    let chair = s.objects.iter().find(|o| o.model_id == "chair_b").unwrap();
    assert_eq!(chair.split, None, "split files are optional");

    std::fs::remove_file(root.join("part").join(SYNSET_OFFSET_FILE)).unwrap();
    let e = scan(&v0(root), None).unwrap_err();
    assert!(matches!(e, SourceError::MissingFile { .. }), "{e}");
    assert!(e.to_string().contains("synsetoffset2category.txt"), "{e}");
    assert!(e.to_string().contains("source.part_root"), "{e}");
}

#[test]
fn model_ids_must_be_plain_names() {
    for bad in ["", "a/b", "a\\b", "..", "a..b", ".hidden", "a\0b", "a\nb"] {
        assert!(check_model_id(bad).is_err(), "{bad:?}");
    }
    for good in ["1a2b3c", "mug_a", "chair-07", "a.b"] {
        assert!(check_model_id(good).is_ok(), "{good:?}");
    }
}
