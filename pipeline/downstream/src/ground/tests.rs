//! Unit tests of this module.

use super::*;
use langshape_grounding::FpConfig;
use langshape_grounding::GroundingConfig;
use langshape_grounding::GroundingModel;
use langshape_grounding::SaConfig;
use std::path::Path;
use std::path::PathBuf;

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

const PTS: [[f32; 3]; 3] = [
    [0.1, -0.25, 3.5],
    [1e-7, 2.0, -0.125],
    [0.333_333_34, 0.0, 1.0],
];

fn f32le(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

#[test]
fn ascii_ply_skips_other_properties_and_elements() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from(
        "ply\r\nformat ascii 1.0\r\ncomment made by a test\r\nelement camera 1\r\nproperty float a\r\nproperty list uchar int idx\r\nelement vertex 3\r\nproperty uchar red\r\nproperty float x\r\nproperty double y\r\nproperty list uint8 float extra\r\nproperty float z\r\nelement face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n",
    );
    text.push_str("7.5 2 4 5\n");
    for p in PTS {
        text.push_str(&format!("200 {} {} 2 9 9 {}\n", p[0], p[1], p[2]));
    }
    text.push_str("3 0 1 2\n");
    let p = write(dir.path(), "a.ply", text.as_bytes());
    assert_eq!(read_ply(&p).unwrap(), PTS.to_vec());
    let c = read_cloud(&p, None).unwrap();
    assert_eq!(c.points_m, PTS.to_vec());
}

#[test]
fn binary_ply_reads_float_and_double_and_skips_lists() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = b"ply\nformat binary_little_endian 1.0\nelement meta 2\nproperty short s\nproperty double d\nelement vertex 3\nproperty double x\nproperty list ushort int l\nproperty float y\nproperty float z\nproperty uchar alpha\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n".to_vec();
    for i in 0..2i16 {
        bytes.extend_from_slice(&i.to_le_bytes());
        bytes.extend_from_slice(&1.5f64.to_le_bytes());
    }
    for (i, p) in PTS.iter().enumerate() {
        bytes.extend_from_slice(&f64::from(p[0]).to_le_bytes());
        bytes.extend_from_slice(&(i as u16).to_le_bytes());
        for j in 0..i as i32 {
            bytes.extend_from_slice(&j.to_le_bytes());
        }
        bytes.extend_from_slice(&f32le(&[p[1], p[2]]));
        bytes.push(255);
    }
    bytes.push(3);
    for j in 0..3i32 {
        bytes.extend_from_slice(&j.to_le_bytes());
    }
    let p = write(dir.path(), "b.ply", &bytes);
    assert_eq!(read_ply(&p).unwrap(), PTS.to_vec());
    // truncated inside the vertex data
    let cut = write(dir.path(), "cut.ply", &bytes[..bytes.len() - 20]);
    let e = format!("{:#}", read_ply(&cut).unwrap_err());
    assert!(e.contains("cut.ply") && e.contains("ends early"), "{e}");
}

#[test]
fn bad_plys_fail_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &str, &str); 5] = [
        (
            "big.ply",
            "ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
            "big_endian",
        ),
        (
            "noz.ply",
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n",
            "`z`",
        ),
        (
            "nohead.ply",
            "ply\nformat ascii 1.0\nelement vertex 1\n",
            "end_header",
        ),
        ("notply.ply", "solid cube\n", "first line"),
        (
            "short.ply",
            "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n4 5\n",
            "ends early",
        ),
    ];
    for (name, text, what) in cases {
        let p = write(dir.path(), name, text.as_bytes());
        let e = format!("{:#}", read_cloud(&p, None).unwrap_err());
        assert!(e.contains(name) && e.contains(what), "{name}: {e}");
    }
    // zero vertices and a NaN are refused by read_cloud
    let empty = write(
        dir.path(),
        "empty.ply",
        b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
    );
    let e = format!("{:#}", read_cloud(&empty, None).unwrap_err());
    assert!(e.contains("empty.ply") && e.contains("no points"), "{e}");
    let nan = write(
        dir.path(),
        "nan.ply",
        b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\nnan 0 inf\n",
    );
    let e = format!("{:#}", read_cloud(&nan, None).unwrap_err());
    assert!(e.contains("nan.ply") && e.contains("point 1"), "{e}");
}

/// An NPY file as numpy.save writes it (version 1 or 2 header).
fn npy(version: u8, descr: &str, fortran: bool, shape: &str, data: &[u8]) -> Vec<u8> {
    let dict = format!(
        "{{'descr': '{descr}', 'fortran_order': {}, 'shape': {shape}, }}",
        if fortran { "True" } else { "False" }
    );
    let prefix = if version == 1 { 10 } else { 12 };
    let pad = (64 - (prefix + dict.len() + 1) % 64) % 64;
    let header = format!("{dict}{}\n", " ".repeat(pad));
    let mut out = b"\x93NUMPY".to_vec();
    out.extend_from_slice(&[version, 0]);
    if version == 1 {
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    } else {
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    }
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

#[test]
fn npy_reads_f4_f8_v1_v2_and_the_first_three_columns() {
    let dir = tempfile::tempdir().unwrap();
    let flat: Vec<f32> = PTS.iter().flatten().copied().collect();
    let p = write(
        dir.path(),
        "a.npy",
        &npy(1, "<f4", false, "(3, 3)", &f32le(&flat)),
    );
    assert_eq!(read_npy(&p).unwrap(), PTS.to_vec());
    // (N, 5) float64, version 2: columns 3 and 4 are ignored
    let mut wide = Vec::new();
    for q in PTS {
        for v in [q[0], q[1], q[2], 9.0, -9.0] {
            wide.extend_from_slice(&f64::from(v).to_le_bytes());
        }
    }
    let p = write(dir.path(), "b.npy", &npy(2, "<f8", false, "(3, 5)", &wide));
    assert_eq!(read_cloud(&p, None).unwrap().points_m, PTS.to_vec());
    // our own writer's output reads back as a vector header numpy accepts
    let v = npy_f32_vector(&[0.25, 1.0]);
    assert_eq!((10 + u16::from_le_bytes([v[8], v[9]]) as usize) % 64, 0);
    assert!(String::from_utf8_lossy(&v).contains("'shape': (2,)"));
    assert_eq!(&v[v.len() - 8..], &f32le(&[0.25, 1.0])[..]);
}

#[test]
fn bad_npys_fail_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let nine = f32le(&[0.0; 9]);
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "fortran.npy",
            npy(1, "<f4", true, "(3, 3)", &nine),
            "Fortran",
        ),
        ("int.npy", npy(1, "<i4", false, "(3, 3)", &nine), "<i4"),
        (
            "be.npy",
            npy(1, ">f4", false, "(3, 3)", &nine),
            "big-endian",
        ),
        ("flat.npy", npy(1, "<f4", false, "(9,)", &nine), "2-D"),
        (
            "two.npy",
            npy(1, "<f4", false, "(4, 2)", &f32le(&[0.0; 8])),
            "3 columns",
        ),
        (
            "short.npy",
            npy(1, "<f4", false, "(4, 3)", &nine),
            "truncated",
        ),
        ("junk.npy", b"hello world, not numpy".to_vec(), "magic"),
    ];
    for (name, bytes, what) in cases {
        let p = write(dir.path(), name, &bytes);
        let e = format!("{:#}", read_cloud(&p, None).unwrap_err());
        assert!(e.contains(name) && e.contains(what), "{name}: {e}");
    }
    let p = write(dir.path(), "x.npy", &npy(1, "<f4", false, "(3, 3)", &nine));
    let e = format!("{:#}", read_cloud(&p, Some(0)).unwrap_err());
    assert!(e.contains("--row"), "{e}");
    let e = format!(
        "{:#}",
        read_cloud(&dir.path().join("c.xyz"), None).unwrap_err()
    );
    assert!(e.contains("c.xyz") && e.contains(".ply"), "{e}");
}

#[test]
fn parquet_rows_of_a_clouds_table() {
    use langshape_schema::{CloudKind, CloudRecord};
    let dir = tempfile::tempdir().unwrap();
    let row = |obs: u16, points: Vec<[f32; 3]>| CloudRecord {
        object_id: "03797390/m0".into(),
        category: "mug".into(),
        observation: obs,
        kind: if obs == 0 {
            CloudKind::Full
        } else {
            CloudKind::Partial
        },
        placement: (obs > 0).then_some(0),
        viewpoint: (obs > 0).then_some(obs - 1),
        normals: vec![[0.0, 1.0, 0.0]; points.len()],
        labels: vec![36; points.len()],
        face_index: vec![0; points.len()],
        hit_count: points.len() as u32,
        world_from_object: None,
        world_from_camera: None,
        intrinsics: None,
        points,
    };
    let rows = vec![row(0, PTS.to_vec()), row(1, vec![[f32::NAN, 0.0, 0.0]])];
    let batch = langshape_schema::tables::clouds_to_batch(&rows).unwrap();
    let p = dir.path().join("shard-00000-of-00001.parquet");
    langshape_engine::writer::write_parquet(&p, &batch, 1024, &[]).unwrap();
    let c = read_cloud(&p, Some(0)).unwrap();
    assert_eq!(c.points_m, PTS.to_vec());
    assert!(c.description.contains("03797390/m0"), "{}", c.description);
    for (r, what) in [
        (None, "--row N (0 to 1)"),
        (Some(2), "out of range"),
        (Some(1), "finite"),
    ] {
        let e = format!("{:#}", read_cloud(&p, r).unwrap_err());
        assert!(e.contains("shard-00000") && e.contains(what), "{r:?}: {e}");
    }
}

#[test]
fn sampling_is_seeded_and_covers_small_clouds() {
    let a = sample_indices(100, 16, 1);
    assert_eq!(a, sample_indices(100, 16, 1));
    assert_ne!(a, sample_indices(100, 16, 2));
    assert_eq!(a.len(), 16);
    assert!(a.windows(2).all(|w| w[0] < w[1]) && a[15] < 100);
    let b = sample_indices(5, 16, 1);
    assert_eq!(b.len(), 16);
    assert_eq!(&b[..5], &[0, 1, 2, 3, 4]);
    assert!(b.iter().all(|&i| i < 5));
}

#[test]
fn grid_nearest_matches_brute_force() {
    let mut rng = langshape_geometry::Rng::from_u64(5);
    let mut cloud: Vec<[f32; 3]> = (0..300)
        .map(|_| {
            [
                rng.range(-1.0, 1.0) as f32,
                rng.range(0.0, 0.3) as f32,
                rng.range(-2.0, 2.0) as f32,
            ]
        })
        .collect();
    // exact duplicates: the lower index wins
    cloud.push(cloud[7]);
    cloud.push([0.5, 0.5, 0.0]);
    let flat: Vec<[f32; 3]> = (0..50).map(|i| [i as f32 * 0.1, 1.0, 0.0]).collect();
    for points in [cloud, flat, vec![[1.0, 1.0, 1.0]; 3]] {
        let grid = Grid::new(&points);
        for _ in 0..400 {
            let q = [
                rng.range(-3.0, 3.0),
                rng.range(-1.0, 2.0),
                rng.range(-3.0, 3.0),
            ];
            let brute = (0..points.len())
                .map(|i| {
                    let p = points[i].map(f64::from);
                    (
                        (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2),
                        i,
                    )
                })
                .fold(
                    (f64::INFINITY, usize::MAX),
                    |b, c| if c.0 < b.0 { c } else { b },
                );
            assert_eq!(grid.nearest(&q), brute.1, "{q:?}");
        }
        // every point is its own nearest (duplicates: the first copy)
        for (i, p) in points.iter().enumerate() {
            let j = grid.nearest(&p.map(f64::from));
            assert!(j == i || (j < i && points[j] == *p), "{i} -> {j}");
        }
    }
}

fn tiny_model() -> GroundingModel {
    let config = GroundingConfig {
        num_points: 64,
        sa: vec![
            SaConfig {
                npoint: Some(16),
                radius: 0.5,
                nsample: 4,
                mlp: vec![8],
            },
            SaConfig {
                npoint: None,
                radius: 0.0,
                nsample: 0,
                mlp: vec![16],
            },
        ],
        fp: vec![FpConfig { mlp: vec![16] }, FpConfig { mlp: vec![8] }],
        text_embedding_dim: 6,
        text_hidden_dim: 8,
        sentence_feature_dim: 4,
        fusion_mlp: vec![8],
        seed: 3,
        batch_norm: false,
    };
    GroundingModel::new(config, &candle_core::Device::Cpu).unwrap()
}

#[test]
fn grounding_gives_one_probability_per_input_point() {
    let model = tiny_model();
    let emb = [0.3, -0.2, 0.5, 0.0, 1.0, -1.0];
    let mut rng = langshape_geometry::Rng::from_u64(9);
    for n in [1usize, 10, 64, 500] {
        let cloud: Vec<[f32; 3]> = (0..n)
            .map(|_| {
                [
                    rng.range(-0.1, 0.1) as f32,
                    rng.range(0.0, 0.2) as f32,
                    rng.range(-0.1, 0.1) as f32,
                ]
            })
            .collect();
        let g = ground_with_model(&model, &emb, &cloud, 4).unwrap();
        assert_eq!(g.probability.len(), n);
        assert_eq!(g.mask.len(), n);
        assert_eq!(g.sampled.len(), 64);
        assert!(g.probability.iter().all(|p| (0.0..=1.0).contains(p)));
        assert_eq!(g, ground_with_model(&model, &emb, &cloud, 4).unwrap());
        // a model point's own input point carries its probability unchanged, and an
        // input point shares it with the model point nearest it
        if n > 64 {
            let grid = Grid::new(&g.sampled.iter().map(|&i| cloud[i]).collect::<Vec<_>>());
            for (i, p) in cloud.iter().enumerate() {
                let j = g.sampled[grid.nearest(&p.map(f64::from))];
                assert_eq!(g.probability[i], g.probability[j]);
            }
        }
        // the threshold cuts the mask and the region follows it
        let mut g2 = g.clone();
        g2.set_threshold(&cloud, 0.0);
        assert!(g2.mask.iter().all(|&m| m) || g2.probability.contains(&0.0));
        g2.set_threshold(&cloud, 1.0);
        assert_eq!(g2.grounded_points(), 0);
        assert_eq!(g2.region, None);
    }
    let e = ground_with_model(&model, &[0.0; 5], &[[0.0; 3]], 0).unwrap_err();
    assert!(e.to_string().contains("--encoder"), "{e}");
}

#[test]
fn a_missing_model_says_how_to_train_one() {
    let dir = tempfile::tempdir().unwrap();
    let Err(e) = load_model(&dir.path().join("none"), None) else {
        panic!("a folder without a checkpoint loaded");
    };
    let e = format!("{e:#}");
    assert!(e.contains("none") && e.contains("train-grounding"), "{e}");
}

#[test]
fn region_is_the_masked_points_box_and_centroid() {
    let pts = [[0.0, 0.0, 0.0], [2.0, -1.0, 4.0], [4.0, 1.0, 0.0]];
    let r = region(&pts, &[false, true, true]).unwrap();
    assert_eq!(r.centroid_m, [3.0, 0.0, 2.0]);
    assert_eq!(r.aabb_min_m, [2.0, -1.0, 0.0]);
    assert_eq!(r.aabb_max_m, [4.0, 1.0, 4.0]);
    assert_eq!(region(&pts, &[false; 3]), None);
}

#[test]
fn preview_has_its_fixed_size_and_shows_red_only_where_grounded() {
    let model = tiny_model();
    let mut rng = langshape_geometry::Rng::from_u64(2);
    // a tall thin column, so its upper and lower halves project apart
    let cloud: Vec<[f32; 3]> = (0..400)
        .map(|_| {
            [
                rng.range(-0.02, 0.02) as f32,
                rng.range(0.0, 0.3) as f32,
                rng.range(-0.02, 0.02) as f32,
            ]
        })
        .collect();
    let mut g = ground_with_model(&model, &[0.1; 6], &cloud, 1).unwrap();
    let decode = |png_bytes: &[u8]| {
        let mut r = png::Decoder::new(std::io::Cursor::new(png_bytes))
            .read_info()
            .unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        (info.width as usize, info.height as usize, buf)
    };
    // half the cloud (the upper half) grounded by hand
    for (i, p) in cloud.iter().enumerate() {
        g.probability[i] = if p[1] > 0.15 { 0.9 } else { 0.1 };
    }
    g.set_threshold(&cloud, 0.5);
    let png_bytes = preview_png(&cloud, &g, "the top half").unwrap();
    assert_eq!(png_bytes, preview_png(&cloud, &g, "the top half").unwrap());
    let (w, h, px) = decode(&png_bytes);
    assert_eq!((w, h), (PREVIEW_WIDTH_PX, PREVIEW_HEIGHT_PX));
    let reddish = |y0: usize, y1: usize| {
        (y0..y1)
            .flat_map(|y| (0..w).map(move |x| (y * w + x) * 3))
            .filter(|&i| {
                let [r, g, b] = [px[i], px[i + 1], px[i + 2]].map(i32::from);
                r > 100 && r > g + 60 && r > b + 60
            })
            .count()
    };
    // +y is up in the 3/4 view: red above the panel's middle, grey below
    let mid = PREVIEW_PANEL_H_PX / 2;
    assert!(reddish(0, mid) > 1000, "{}", reddish(0, mid));
    assert!(reddish(0, mid) > 5 * reddish(mid, PREVIEW_PANEL_H_PX).max(1));
    // nothing grounded still draws
    g.set_threshold(&cloud, 1.0);
    let (w2, h2, _) = decode(&preview_png(&cloud, &g, "nothing").unwrap());
    assert_eq!((w2, h2), (w, h));
}
