//! The mesh-folder source: side-car rules, labels, sizes, masses and up axes.
use super::*;
use crate::obj::ReadOptions;
use crate::shapenet::{Annotation, load};

const MUG: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n\
    g Handle_geo\nf 1 2 3\nf 1 2 4\ng Cup\nf 1 3 4\ng body\nf 2 3 4\n";

fn folder(sidecar: &str, files: &[(&str, &str)]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join(SIDECAR_FILE), sidecar).unwrap();
    for (name, text) in files {
        std::fs::write(dir.path().join(name), text).unwrap();
    }
    dir
}

fn sidecar_error(sidecar: &str) -> SourceError {
    let dir = folder(sidecar, &[("m.obj", MUG)]);
    let e = scan_mesh_folder(dir.path()).unwrap_err();
    assert!(e.path().ends_with(SIDECAR_FILE), "{e}");
    assert!(e.to_string().contains("parts.toml"), "{e}");
    e
}

#[test]
fn groups_become_face_labels() {
    let dir = folder(
        "[objects.m]\ncategory = \"mug\"\nsplit = \"val\"\n\
         [objects.m.groups]\nHandle_geo = \"handle\"\nCup = \"body\"\n\
         [default]\ncategory = \"03797390\"\nunlabelled = \"body\"\n",
        &[("m.obj", MUG), ("other.OBJ", MUG), ("notes.txt", "x")],
    );
    let s = scan_mesh_folder(dir.path()).unwrap();
    assert!(s.issues.is_empty(), "{:?}", s.issues);
    let ids: Vec<&str> = s.objects.iter().map(|o| o.object_id.as_str()).collect();
    assert_eq!(ids, ["03797390/m", "03797390/other"]);
    let m = &s.objects[0];
    assert_eq!(m.kind, SourceKind::MeshFolder);
    assert_eq!(m.split.as_deref(), Some("val"));
    assert_eq!(m.points_path, dir.path().join(SIDECAR_FILE));
    let got = load(m, &ReadOptions::default()).unwrap();
    // Handle_geo -> handle (36), Cup -> body (37), `body` maps to itself.
    assert_eq!(got.annotation, Annotation::FaceLabels(vec![36, 36, 37, 37]));
    // The default maps nothing but `body`; the rest is `unlabelled`.
    let got = load(&s.objects[1], &ReadOptions::default()).unwrap();
    assert_eq!(got.annotation, Annotation::FaceLabels(vec![37, 37, 37, 37]));
}

/// The one set of declared categories this test process installs (a process holds one).
const DECLARED: &str = "[categories.hammer]\nparts = [\"head\", \"handle\"]\nsize_m = [0.25, 0.35]\n\
    mass_kg = [0.4, 0.7]\n[categories.spoon]\nparts = [\"bowl\", \"handle\"]\n";

#[test]
fn declared_categories_and_sizes_resolve() {
    let hammer = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\ng head\nf 1 2 3\ng grip\nf 1 2 4\n";
    let dir = folder(
        &format!(
            "{DECLARED}[objects.h]\ncategory = \"hammer\"\n[objects.h.groups]\ngrip = \"handle\"\n\
             [objects.s]\ncategory = \"spoon\"\nsize = \"native\"\nmass_kg = 0.04\n\
             [objects.m]\ncategory = \"mug\"\nscale = 0.001\n"
        ),
        &[("h.obj", hammer), ("s.obj", MUG), ("m.obj", MUG)],
    );
    let s = scan_mesh_folder(dir.path()).unwrap();
    let by: BTreeMap<&str, &ObjectSource> =
        s.objects.iter().map(|o| (o.model_id.as_str(), o)).collect();
    assert_eq!(by["h"].object_id, "hammer/h");
    assert_eq!(by["h"].size, SizeRule::CategoryRange(Some([0.25, 0.35])));
    assert_eq!(by["s"].size, SizeRule::Native);
    assert_eq!(by["m"].size, SizeRule::Given(0.001));
    assert_eq!(by["h"].mass, MassRule::CategoryRange(Some([0.4, 0.7])));
    assert_eq!(by["s"].mass, MassRule::Given(0.04));
    assert_eq!(by["m"].mass, MassRule::CategoryRange(None));
    let got = load(by["h"], &ReadOptions::default()).unwrap();
    assert_eq!(got.annotation, Annotation::FaceLabels(vec![50, 51]));
}

#[test]
fn every_up_axis_turns_to_plus_y_by_a_proper_rotation() {
    for (name, axis) in [
        ("+x", [1.0, 0.0, 0.0]),
        ("-x", [-1.0, 0.0, 0.0]),
        ("y", [0.0, 1.0, 0.0]),
        ("-y", [0.0, -1.0, 0.0]),
        ("+z", [0.0, 0.0, 1.0]),
        ("-z", [0.0, 0.0, -1.0]),
    ] {
        let up = UpAxis::parse(name).unwrap();
        assert_eq!(up.to_y_up(axis), [0.0, 1.0, 0.0], "{name}");
        let m = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]].map(|e| up.to_y_up(e));
        let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
        assert_eq!(det, 1.0, "{name}: not a proper rotation");
    }
    assert!(UpAxis::parse("up").is_none());
    let dir = folder(
        "[default]\ncategory = \"mug\"\nup = \"+z\"\nunlabelled = \"body\"\n",
        &[("m.obj", MUG)],
    );
    let s = scan_mesh_folder(dir.path()).unwrap();
    let got = load(&s.objects[0], &ReadOptions::default()).unwrap();
    // The file's vertex (0, 0, 1) is its top: it is now at +y.
    assert!(got.mesh.vertices.contains(&[0.0, 1.0, 0.0]));
    assert!(got.mesh.vertices.contains(&[0.0, 0.0, -1.0]));
    let e = sidecar_error("[default]\ncategory = \"mug\"\nup = \"north\"\n").to_string();
    assert!(e.contains("default.up"), "{e}");
}

#[test]
fn bad_declarations_and_sizes_are_named() {
    let cases = [
        (
            "[categories.mug]\nparts = [\"x\"]\n",
            "categories.\"mug\"",
            "built-in",
        ),
        (
            "[categories.hammer]\nparts = [\"head\"]\nsize_m = [0.3, 0.1]\n",
            "size_m",
            "0 < min <= max",
        ),
        (
            &format!("{DECLARED}[default]\ncategory = \"spoon\"\n"),
            "default.size",
            "size_m = [min, max]",
        ),
        (
            &format!("{DECLARED}[default]\ncategory = \"hammer\"\nsize = \"huge\"\n"),
            "default.size",
            "`huge`",
        ),
        (
            &format!("{DECLARED}[default]\ncategory = \"mug\"\nsize = \"category\"\nscale = 2.0\n"),
            "default.scale",
            "keeps the mesh's size",
        ),
        (
            &format!("{DECLARED}[default]\ncategory = \"hammer\"\nscale = -1.0\n"),
            "default.scale",
            "(0, 1000]",
        ),
        (
            "[default]\ncategory = \"wrench\"\n",
            "default.category",
            "[categories.wrench]",
        ),
    ];
    for (text, key, want) in cases {
        let e = sidecar_error(text).to_string();
        assert!(e.contains(key) && e.contains(want), "{text}: {e}");
    }
}

#[test]
fn labels_follow_cleaning() {
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n\
        g handle\nf 1 2 3\nf 1 1 2\ng body\nf 3 2 1\nf 2 3 4\n";
    let dir = folder("[default]\ncategory = \"mug\"\n", &[("m.obj", text)]);
    let s = scan_mesh_folder(dir.path()).unwrap();
    let got = load(&s.objects[0], &ReadOptions::default()).unwrap();
    assert_eq!(got.clean.degenerate_removed, 1);
    assert_eq!(got.clean.duplicates_removed, 1);
    assert_eq!(got.kept_faces, vec![0, 3]);
    assert_eq!(got.annotation, Annotation::FaceLabels(vec![36, 37]));
}

#[test]
fn unmapped_and_missing_groups_fail_at_load() {
    let dir = folder("[default]\ncategory = \"mug\"\n", &[("m.obj", MUG)]);
    let s = scan_mesh_folder(dir.path()).unwrap();
    let e = load(&s.objects[0], &ReadOptions::default()).unwrap_err();
    assert!(
        matches!(&e, SourceError::UnmappedGroup { group, .. } if group == "Handle_geo"),
        "{e}"
    );
    assert!(e.path().ends_with("m.obj"));
    assert!(
        e.to_string().contains("parts.toml") && e.to_string().contains("default"),
        "{e}"
    );

    let dir = folder(
        "[objects.m]\ncategory = \"mug\"\nunlabelled = \"body\"\n[objects.m.groups]\nHandel = \"handle\"\n",
        &[("m.obj", MUG)],
    );
    let s = scan_mesh_folder(dir.path()).unwrap();
    let e = load(&s.objects[0], &ReadOptions::default()).unwrap_err();
    assert!(
        matches!(&e, SourceError::BadSidecar { key: Some(k), .. } if k == "objects.m.groups.\"Handel\""),
        "{e}"
    );
    assert!(e.to_string().contains("Handle_geo"), "{e}");
}

#[test]
fn sidecar_is_strict() {
    let e = sidecar_error("[default]\ncategory = \"mug\"\ncolour = \"red\"\n");
    assert!(e.to_string().contains("colour"), "{e}");
    let e = sidecar_error("[defaults]\ncategory = \"mug\"\n");
    assert!(e.to_string().contains("defaults"), "{e}");
    let e = sidecar_error("[default]\ncategory = \"teapot\"\n");
    assert!(
        matches!(&e, SourceError::BadSidecar { key: Some(k), .. } if k == "default.category"),
        "{e}"
    );
    let e = sidecar_error("[default]\ncategory = \"mug\"\n[default.groups]\nCup = \"blade\"\n");
    assert!(
        matches!(&e, SourceError::BadSidecar { key: Some(k), .. } if k == "default.groups.\"Cup\""),
        "{e}"
    );
    assert!(e.to_string().contains("handle, body"), "{e}");
    let e = sidecar_error("[default]\ncategory = \"mug\"\nunlabelled = \"lid\"\n");
    assert!(e.to_string().contains("default.unlabelled"), "{e}");
    let e = sidecar_error("[default]\ncategory = \"mug\"\nsplit = \"holdout\"\n");
    assert!(e.to_string().contains("default.split"), "{e}");
    let e = sidecar_error("[objects.ghost]\ncategory = \"mug\"\n");
    assert!(e.to_string().contains("objects.ghost"), "{e}");
    let e = sidecar_error("[default\n");
    assert!(
        matches!(e, SourceError::BadSidecar { key: None, .. }),
        "{e}"
    );

    let dir = tempfile::tempdir().unwrap();
    let e = scan_mesh_folder(dir.path()).unwrap_err();
    assert!(matches!(e, SourceError::MissingFile { .. }), "{e}");
    let e = scan_mesh_folder(&dir.path().join("none")).unwrap_err();
    assert!(e.to_string().contains("source.root"), "{e}");
}

#[test]
fn scan_issues_for_duplicates_bad_names_and_missing_entries() {
    let dir = folder(
        "[objects.a]\ncategory = \"mug\"\n[objects.b]\ncategory = \"mug\"\n",
        &[
            ("a.obj", MUG),
            ("a.OBJ", MUG),
            ("b.obj", MUG),
            ("c.obj", MUG),
            (".hidden.obj", MUG),
            ("x..y.obj", MUG),
        ],
    );
    let s = scan_mesh_folder(dir.path()).unwrap();
    let ids: Vec<&str> = s.objects.iter().map(|o| o.object_id.as_str()).collect();
    assert_eq!(ids, ["03797390/b"]);
    let dups: Vec<&ScanIssue> = s
        .issues
        .iter()
        .filter(|i| matches!(i.error, SourceError::DuplicateModelId { .. }))
        .collect();
    assert_eq!(dups.len(), 2, "{:#?}", s.issues);
    assert!(
        dups.iter()
            .all(|i| i.object_id.as_deref() == Some("03797390/a"))
    );
    assert!(
        dups[0].error.to_string().contains("a.obj"),
        "{}",
        dups[0].error
    );
    let bad_ids = s
        .issues
        .iter()
        .filter(|i| matches!(i.error, SourceError::BadModelId { .. }))
        .count();
    assert_eq!(bad_ids, 2, "{:#?}", s.issues);
    assert!(s.issues.iter().any(|i| {
        matches!(&i.error, SourceError::BadSidecar { key: Some(k), .. } if k == "objects.c")
    }));
    assert_eq!(s.issues.len(), 5, "{:#?}", s.issues);
}
