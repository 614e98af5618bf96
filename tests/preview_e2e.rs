//! End-to-end test of `langshape preview` over a real build of one procedural mug: the PNG
//! decodes to the expected size, shows both parts' colours and both grasp outcomes, is the
//! same bytes twice, and bad requests fail with messages that say what to do.

// Test helpers outside #[test] functions fail loudly by design.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::support::*;

use std::path::Path;

use langshape_preview::{FAILURE_COLOUR, PART_PALETTE, SUCCESS_COLOUR};

/// Decoded RGB8 image: width, height, pixels.
fn decode(bytes: &[u8]) -> (usize, usize, Vec<[u8; 3]>) {
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    let px = buf[..info.buffer_size()]
        .chunks(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (info.width as usize, info.height as usize, px)
}

/// Whether `p` is `base` darkened by shading (a multiple of it, within rounding).
fn shade_of(p: [u8; 3], base: [u8; 3]) -> bool {
    let dot = |a: [u8; 3], b: [u8; 3]| {
        (0..3)
            .map(|k| f64::from(a[k]) * f64::from(b[k]))
            .sum::<f64>()
    };
    let s = dot(p, base) / dot(base, base);
    (0.35..=1.05).contains(&s)
        && (0..3).all(|k| (f64::from(p[k]) - s * f64::from(base[k])).abs() < 6.0)
}

fn near(p: [u8; 3], c: [u8; 3]) -> bool {
    (0..3).all(|k| p[k].abs_diff(c[k]) <= 8)
}

#[test]
fn preview_of_a_built_mug_shows_parts_grasps_and_caption_deterministically() {
    let tmp = tempfile::tempdir().unwrap();
    let m = manifest(tmp.path(), "pv", &["mug"], 1, "");
    let out = tmp.path().join("out");
    let out_s = out.to_str().unwrap();
    ok(&["build", m.to_str().unwrap(), "--out", out_s, "--quiet"]);

    // Which outcomes exist for this mug.
    let labels: Vec<langshape_schema::grasp_labels::GraspLabelRecord> =
        std::fs::read_dir(out.join("grasp_labels"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .flat_map(|p| {
                let f = std::fs::File::open(p).unwrap();
                parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(f)
                    .unwrap()
                    .build()
                    .unwrap()
                    .map(|b| b.unwrap())
                    .collect::<Vec<_>>()
            })
            .flat_map(|b| langshape_schema::grasp_labels::grasp_labels_from_batch(&b).unwrap())
            .collect();
    let any_success = labels.iter().any(|l| l.success);
    let any_failure = labels.iter().any(|l| !l.success);
    assert!(!labels.is_empty());

    for view in ["0", "5"] {
        let png_a = tmp.path().join(format!("a{view}.png"));
        let png_b = tmp.path().join(format!("b{view}.png"));
        let said = ok(&[
            "preview",
            out_s,
            "--object",
            "mug",
            "--view",
            view,
            "--out",
            png_a.to_str().unwrap(),
        ]);
        assert!(said.contains("caption: "), "{said}");
        ok(&[
            "preview",
            out_s,
            "--object",
            "mug",
            "--view",
            view,
            "--out",
            png_b.to_str().unwrap(),
        ]);
        let bytes = std::fs::read(&png_a).unwrap();
        assert_eq!(
            bytes,
            std::fs::read(&png_b).unwrap(),
            "view {view} not deterministic"
        );
        let (w, h, px) = decode(&bytes);
        assert_eq!(w, 1024);
        assert!(h > 600 && h < 1000, "{h}");
        // The panel: right of the 300 px legend, under the title band.
        let panel: Vec<[u8; 3]> = (80..h - 100)
            .flat_map(|y| (300..w).map(move |x| (x, y)))
            .map(|(x, y)| px[y * w + x])
            .collect();
        let count = |f: &dyn Fn([u8; 3]) -> bool| panel.iter().filter(|p| f(**p)).count();
        // Mug parts: handle (palette 0) and body (palette 1), shaded.
        assert!(
            count(&|p| shade_of(p, PART_PALETTE[1])) > 2000,
            "view {view}: no body colour"
        );
        // The full view draws from every grasp (a partial view only from those reachable in
        // its placement, which may all share one outcome).
        if view == "0" {
            assert!(
                count(&|p| shade_of(p, PART_PALETTE[0])) > 50,
                "no handle colour"
            );
            if any_success {
                assert!(count(&|p| near(p, SUCCESS_COLOUR)) > 30, "no green");
            }
            if any_failure {
                assert!(count(&|p| near(p, FAILURE_COLOUR)) > 30, "no red");
            }
        }
    }

    // A narrower image and one part's grasps only.
    let small = tmp.path().join("small.png");
    ok(&[
        "preview",
        out_s,
        "--object",
        "mug",
        "--part",
        "handle",
        "--mode",
        "full_data",
        "--grasps",
        "2",
        "--width",
        "640",
        "--out",
        small.to_str().unwrap(),
    ]);
    assert_eq!(decode(&std::fs::read(&small).unwrap()).0, 640);

    // Clear errors.
    let e = err(&["preview", out_s, "--object", "nosuch", "--out", "x.png"]);
    assert!(
        e.contains("no object `nosuch`") && e.contains("03797390/"),
        "{e}"
    );
    let e = err(&[
        "preview", out_s, "--object", "mug", "--view", "40", "--out", "x.png",
    ]);
    assert!(
        e.contains("view 40 is out of range") && e.contains("to 12"),
        "{e}"
    );
    let e = err(&[
        "preview", out_s, "--object", "mug", "--part", "wing", "--out", "x.png",
    ]);
    assert!(e.contains("handle") && e.contains("body"), "{e}");
    let e = err(&[
        "preview", out_s, "--object", "mug", "--mode", "poetry", "--out", "x.png",
    ]);
    assert!(e.contains("known_all"), "{e}");
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = err(&[
        "preview",
        empty.to_str().unwrap(),
        "--object",
        "mug",
        "--out",
        "x.png",
    ]);
    assert!(
        e.contains("no `objects` table") && e.contains("langshape build"),
        "{e}"
    );
    assert!(!Path::new("x.png").exists());
}
