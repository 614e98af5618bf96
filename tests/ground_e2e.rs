//! End-to-end test of `langshape ground` on a real build of one procedural mug and a model
//! trained on it for one tiny epoch: the same partial view as PLY, as NPY and as a row of the
//! `clouds` table gives one probability and mask entry per input point, the same answer from
//! all three, the same bytes twice, a PNG of the documented size and a plain report when
//! nothing passes the threshold; a broken PLY fails naming the file. Needs all-MiniLM-L6-v2
//! (run scripts/setup.sh).

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::support::*;

use std::path::Path;

use langshape_schema::{CloudKind, CloudRecord};

/// An ASCII PLY with the normals as extra vertex properties and a face element after the
/// vertices (both must be skipped); f32 `{}` formatting round-trips exactly.
fn write_ply(path: &Path, c: &CloudRecord) {
    let mut text = format!(
        "ply\nformat ascii 1.0\ncomment a langshape partial view\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n",
        c.points.len()
    );
    for (p, n) in c.points.iter().zip(&c.normals) {
        text.push_str(&format!(
            "{} {} {} {} {} {}\n",
            p[0], p[1], p[2], n[0], n[1], n[2]
        ));
    }
    text.push_str("3 0 1 2\n");
    std::fs::write(path, text).unwrap();
}

/// An NPY v1 `<f4` array of shape (N, 6): x y z then the normals.
fn write_npy(path: &Path, c: &CloudRecord) {
    let dict = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, 6), }}",
        c.points.len()
    );
    let pad = (64 - (10 + dict.len() + 1) % 64) % 64;
    let header = format!("{dict}{}\n", " ".repeat(pad));
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for (p, n) in c.points.iter().zip(&c.normals) {
        for v in p.iter().chain(n) {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    std::fs::write(path, bytes).unwrap();
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn ground_a_partial_view_given_as_ply_npy_and_parquet_row() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let build = t.join("build");
    let model = t.join("model");
    let (b, m) = (build.to_str().unwrap(), model.to_str().unwrap());
    build_ok(&manifest(t, "mug", &["mug"], 1, ""), &build);
    ok(&[
        "train-grounding",
        b,
        "--out",
        m,
        "--epochs",
        "1",
        "--batch-size",
        "2",
        "--max-examples",
        "2",
        "--modes",
        "known_all",
    ]);

    // the first partial view of the one clouds shard
    let shard = table_files(&build, "clouds").remove(0);
    let rows = read_rows(
        &build,
        "clouds",
        langshape_schema::tables::clouds_from_batch,
    );
    let row = rows
        .iter()
        .position(|c| c.kind == CloudKind::Partial)
        .unwrap();
    let cloud = &rows[row];
    let n = cloud.points.len();
    assert!(n > 0);
    let (ply, npy) = (t.join("view.ply"), t.join("view.npy"));
    write_ply(&ply, cloud);
    write_npy(&npy, cloud);

    let query = "grab the mug by its handle";
    let ground = |cloud_args: &[&str], out: &Path, extra: &[&str]| -> String {
        let mut args = vec!["ground"];
        args.extend_from_slice(cloud_args);
        args.extend_from_slice(&["--query", query, "--model", m, "--out"]);
        args.push(out.to_str().unwrap());
        args.extend_from_slice(extra);
        ok(&args)
    };
    let (j_ply, j_npy, j_row, j_again) = (
        t.join("ply.json"),
        t.join("npy.json"),
        t.join("row.json"),
        t.join("again.json"),
    );
    let (png, png_again) = (t.join("g.png"), t.join("g2.png"));
    let stdout = ground(
        &["--cloud", ply.to_str().unwrap()],
        &j_ply,
        &["--preview", png.to_str().unwrap()],
    );
    assert!(stdout.contains(&format!("{n} points")), "{stdout}");
    assert!(stdout.contains("grounded:"), "{stdout}");
    ground(&["--cloud", npy.to_str().unwrap()], &j_npy, &[]);
    let row_text = row.to_string();
    let row_out = ground(
        &["--cloud", shard.to_str().unwrap(), "--row", &row_text],
        &j_row,
        &[],
    );
    assert!(row_out.contains(&cloud.object_id), "{row_out}");
    ground(
        &["--cloud", ply.to_str().unwrap()],
        &j_again,
        &["--preview", png_again.to_str().unwrap()],
    );

    // one entry per input point, probabilities in [0, 1], a consistent summary
    let r = json(&j_ply);
    // JSON holds each f32 in its shortest form: read back as f32, it is the same value
    let prob: Vec<f32> = r["probability"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap() as f32)
        .collect();
    let mask: Vec<bool> = r["mask"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_bool().unwrap())
        .collect();
    assert_eq!((prob.len(), mask.len()), (n, n));
    assert_eq!(r["points"], n);
    assert!(prob.iter().all(|p| (0.0..=1.0).contains(p)));
    let k = mask.iter().filter(|&&x| x).count();
    assert_eq!(r["grounded_points"], k);
    for (p, x) in prob.iter().zip(&mask) {
        assert_eq!(*x, *p > 0.5);
    }
    assert_eq!(r["region"].is_null(), k == 0);
    assert_eq!(r["query"], query);
    // the same cloud from the three readers gives the same answer; a rerun the same bytes
    for other in [&j_npy, &j_row] {
        let o = json(other);
        assert_eq!(o["probability"], r["probability"], "{}", other.display());
        assert_eq!(o["mask"], r["mask"], "{}", other.display());
        assert_eq!(o["region"], r["region"], "{}", other.display());
    }
    assert_eq!(
        std::fs::read(&j_ply).unwrap(),
        std::fs::read(&j_again).unwrap()
    );
    let png_bytes = std::fs::read(&png).unwrap();
    assert_eq!(png_bytes, std::fs::read(&png_again).unwrap());
    let decoder = png::Decoder::new(std::io::Cursor::new(&png_bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (1024, 848));

    // --out .npy: the probabilities as float32, shape (N,); an empty region is no error
    let npy_out = t.join("p.npy");
    let stdout = ground(
        &["--cloud", npy.to_str().unwrap()],
        &npy_out,
        &["--threshold", "1"],
    );
    assert!(stdout.contains("no point of"), "{stdout}");
    let bytes = std::fs::read(&npy_out).unwrap();
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = String::from_utf8_lossy(&bytes[10..10 + header_len]);
    assert!(
        header.contains("'descr': '<f4'") && header.contains(&format!("'shape': ({n},)")),
        "{header}"
    );
    let values: Vec<f32> = bytes[10 + header_len..]
        .chunks(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    assert_eq!(values.len(), n);
    assert_eq!(values, prob);

    // a broken PLY fails naming the file; nothing is written
    let broken = t.join("broken.ply");
    std::fs::write(
        &broken,
        "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nend_header\n1 2\n3 4\n",
    )
    .unwrap();
    let out = t.join("broken.json");
    let e = err(&[
        "ground",
        "--cloud",
        broken.to_str().unwrap(),
        "--query",
        query,
        "--model",
        m,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(e.contains("broken.ply") && e.contains("`z`"), "{e}");
    assert!(!out.exists());
}
