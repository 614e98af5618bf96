//! Tests of the procedural source: mesh invariants, part coverage, determinism, the v0 frame.

use super::*;
use langshape_schema::CATEGORIES;
use nalgebra::Point3;

fn v2_point(p: [f32; 3]) -> Point3<f64> {
    Point3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

const SEEDS: [u64; 6] = [1, 2, 3, 17, 99, 12345];

fn object(c: &'static Category, seed: u64) -> ProceduralObject {
    generate(c, &mut Rng::from_u64(seed))
}

fn part_areas(obj: &ProceduralObject) -> Vec<f64> {
    let mut areas = vec![0.0; obj.category.num_parts() + 1];
    for (t, &l) in obj.mesh.triangles.iter().zip(&obj.face_labels) {
        areas[l as usize] += obj.mesh.triangle_area(*t);
    }
    areas
}

#[test]
fn every_category_meets_the_contract() {
    for c in &CATEGORIES {
        for seed in SEEDS {
            let obj = object(c, seed);
            let what = format!("{} seed {seed}", c.name);
            obj.mesh.validate().unwrap();
            let n = obj.mesh.triangles.len();
            assert!((2000..=20_000).contains(&n), "{what}: {n} triangles");
            assert_eq!(obj.face_labels.len(), n, "{what}");
            let k = c.num_parts() as u8;
            assert!(
                obj.face_labels.iter().all(|&l| (1..=k).contains(&l)),
                "{what}"
            );
            let areas = part_areas(&obj);
            let total: f64 = areas.iter().sum();
            assert_eq!(areas.len(), k as usize + 1);
            for (l, area) in areas.iter().enumerate().skip(1) {
                let share = area / total;
                assert!(
                    share >= 0.02,
                    "{what}: part {l} ({}) has {share:.4}",
                    c.parts[l - 1]
                );
            }
            let bbox = obj.mesh.aabb();
            assert!(
                (bbox.diagonal() - 1.0).abs() < 1e-5,
                "{what}: {}",
                bbox.diagonal()
            );
            for k in 0..3 {
                assert!(
                    bbox.center()[k].abs() < 1e-5,
                    "{what}: centre {:?}",
                    bbox.center()
                );
            }
            assert!(obj.mesh.signed_volume() > 0.0, "{what}");
            assert!(
                obj.mesh.triangle_areas().iter().all(|&a| a > 0.0),
                "{what}: zero-area face"
            );
        }
    }
}

#[test]
fn every_part_is_closed_and_outward() {
    // Primitives never share vertices, so the whole mesh is a union of closed shells.
    for c in &CATEGORIES {
        let obj = object(c, 5);
        super::prim::tests::assert_closed(&obj.mesh);
        // Each connected shell encloses positive volume, so no primitive is inside out.
        let mut parent: Vec<u32> = (0..obj.mesh.vertices.len() as u32).collect();
        fn root(parent: &mut [u32], mut v: u32) -> u32 {
            while parent[v as usize] != v {
                parent[v as usize] = parent[parent[v as usize] as usize];
                v = parent[v as usize];
            }
            v
        }
        for t in &obj.mesh.triangles {
            let a = root(&mut parent, t[0]);
            for &v in &t[1..] {
                let b = root(&mut parent, v);
                parent[b as usize] = a;
            }
        }
        let mut volume = std::collections::BTreeMap::<u32, f64>::new();
        for t in &obj.mesh.triangles {
            let [a, b, c] = obj.mesh.triangle_points(*t);
            let shell = root(&mut parent, t[0]);
            *volume.entry(shell).or_default() += a.coords.dot(&b.coords.cross(&c.coords)) / 6.0;
        }
        assert!(volume.len() > 1, "{}", c.name);
        for (shell, v) in volume {
            assert!(
                v > 0.0,
                "{}: shell at vertex {shell} has volume {v}",
                c.name
            );
        }
    }
}

#[test]
fn deterministic_and_seed_dependent() {
    for c in &CATEGORIES {
        let a = object(c, 7);
        let b = object(c, 7);
        assert_eq!(a, b, "{}", c.name);
        let other = object(c, 8);
        assert_ne!(a.mesh.vertices, other.mesh.vertices, "{}", c.name);
    }
}

#[test]
fn fronts_and_ups_follow_v2_axes() {
    let by = |name: &str| CATEGORIES.iter().find(|c| c.name == name).unwrap();
    // The car's hood and the airplane's nose face +Z; the chair's back is at -Z.
    let centre_of = |obj: &ProceduralObject, label: u8| {
        let mut sum = Vector3::zeros();
        let mut n = 0.0;
        for (t, &l) in obj.mesh.triangles.iter().zip(&obj.face_labels) {
            if l == label {
                for &v in t {
                    sum += v2_point(obj.mesh.vertices[v as usize]).coords;
                    n += 1.0;
                }
            }
        }
        sum / n
    };
    for seed in SEEDS {
        let car = object(by("car"), seed);
        assert!(centre_of(&car, 2).z > 0.1);
        let chair = object(by("chair"), seed);
        assert!(centre_of(&chair, 1).z < 0.0);
        assert!(centre_of(&chair, 1).y > centre_of(&chair, 3).y);
        let lamp = object(by("lamp"), seed);
        assert!(centre_of(&lamp, 2).y > centre_of(&lamp, 1).y);
        let rocket = object(by("rocket"), seed);
        assert!(centre_of(&rocket, 3).y > centre_of(&rocket, 2).y);
    }
}

#[test]
fn annotation_points_live_on_the_surface_in_v0() {
    let r = v2_to_v0();
    let p = r * Vector3::new(1.0, 2.0, 3.0);
    assert!((p - Vector3::new(3.0, 2.0, -1.0)).norm() < 1e-12);
    for c in &CATEGORIES {
        let obj = object(c, 3);
        let mut rng = Rng::from_u64(11);
        let a = annotate(&obj, &mut rng, DEFAULT_ANNOTATION_POINTS);
        assert_eq!(a.points.len(), DEFAULT_ANNOTATION_POINTS);
        assert_eq!(a.labels.len(), DEFAULT_ANNOTATION_POINTS);
        let k = c.num_parts() as u8;
        assert!(a.labels.iter().all(|&l| (1..=k).contains(&l)));
        for l in 1..=k {
            assert!(a.labels.contains(&l), "{} misses label {l}", c.name);
        }
        let n = a.points.len() as f64;
        let centroid: Vector3<f64> = a
            .points
            .iter()
            .map(|p| Vector3::from(*p))
            .sum::<Vector3<f64>>()
            / n;
        assert!(centroid.norm() < 1e-3, "{}", c.name);
        let max = a
            .points
            .iter()
            .map(|p| Vector3::from(*p).norm())
            .fold(0.0, f64::max);
        assert!((max - 1.0).abs() < 0.01, "{}: {max}", c.name);
        assert!((a.v0_from_v2.isometry.rotation.angle_to(&r)) < 1e-12);

        // Each point, mapped back into v2, lies on a triangle of its own label.
        let v2_from_v0 = a.v0_from_v2.inverse();
        let tol = 6.0 * ANNOTATION_NOISE_SIGMA_V0 * 3f64.sqrt() / a.v0_from_v2.scaling();
        for (p, &l) in a.points.iter().zip(&a.labels).step_by(25) {
            let q = v2_from_v0.transform_point(&Point3::from(Vector3::from(*p)));
            let d = obj
                .mesh
                .triangles
                .iter()
                .zip(&obj.face_labels)
                .filter(|(_, fl)| **fl == l)
                .map(|(t, _)| point_triangle_distance(&q, &obj.mesh.triangle_points(*t)))
                .fold(f64::INFINITY, f64::min);
            assert!(d < tol, "{}: point off its part by {d} (tol {tol})", c.name);
        }
        let (pts, labels) =
            annotation_points(&obj, &mut Rng::from_u64(11), DEFAULT_ANNOTATION_POINTS);
        assert_eq!((pts, labels), (a.points.clone(), a.labels.clone()));
    }
}

fn point_triangle_distance(p: &Point3<f64>, t: &[Point3<f64>; 3]) -> f64 {
    // Ericson, Real-Time Collision Detection, 5.1.5.
    let (a, b, c) = (t[0], t[1], t[2]);
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (p - a).norm();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (p - b).norm();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (p - (a + ab * v)).norm();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (p - c).norm();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (p - (a + ac * w)).norm();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (p - (b + (c - b) * w)).norm();
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    (p - (a + ab * v + ac * w)).norm()
}

/// Prints triangle counts, part shares and timings, and writes one OBJ per category to /tmp
/// (`cargo test --release -p langshape-source procedural::tests::report -- --ignored
/// --nocapture`).
#[test]
#[ignore]
fn report() {
    use std::io::Write;
    for c in &CATEGORIES {
        let obj = object(c, 1);
        let areas = part_areas(&obj);
        let total: f64 = areas.iter().sum();
        let shares: Vec<String> = (1..areas.len())
            .map(|l| format!("{}={:.3}", c.parts[l - 1], areas[l] / total))
            .collect();
        let reps = 200;
        let t = std::time::Instant::now();
        let mut tris = 0;
        for s in 0..reps {
            tris += object(c, 1000 + s).mesh.triangles.len();
        }
        let ms = t.elapsed().as_secs_f64() * 1e3 / reps as f64;
        println!(
            "{:<11} {:>6} tris (mean {:>6})  {ms:.3} ms/object  {}",
            c.name,
            obj.mesh.triangles.len(),
            tris / reps as usize,
            shares.join(" ")
        );
        let path = format!("/tmp/langshape_procedural_{}.obj", c.name);
        let mut f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        for v in &obj.mesh.vertices {
            writeln!(f, "v {} {} {}", v[0], v[1], v[2]).unwrap();
        }
        let mut last = 0;
        for (t, &l) in obj.mesh.triangles.iter().zip(&obj.face_labels) {
            if l != last {
                writeln!(f, "g {}_{}", l, c.parts[l as usize - 1]).unwrap();
                last = l;
            }
            writeln!(f, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1).unwrap();
        }
    }
}

/// The smallest part share and the triangle range over many seeds
/// (`... procedural::tests::sweep_seeds -- --ignored --nocapture`).
#[test]
#[ignore]
fn sweep_seeds() {
    for c in &CATEGORIES {
        let mut min_share = vec![f64::INFINITY; c.num_parts() + 1];
        let (mut lo, mut hi) = (usize::MAX, 0);
        for seed in 0..500 {
            let obj = object(c, 10_000 + seed);
            let areas = part_areas(&obj);
            let total: f64 = areas.iter().sum();
            for (m, a) in min_share.iter_mut().zip(&areas) {
                *m = m.min(a / total);
            }
            lo = lo.min(obj.mesh.triangles.len());
            hi = hi.max(obj.mesh.triangles.len());
        }
        let shares: Vec<String> = (1..min_share.len())
            .map(|l| format!("{}>={:.3}", c.parts[l - 1], min_share[l]))
            .collect();
        println!("{:<11} tris {lo}..{hi}  {}", c.name, shares.join(" "));
    }
}

/// The shells (vertex-connected pieces) of a mesh.
fn shells(m: &Mesh) -> usize {
    let mut parent: Vec<u32> = (0..m.vertices.len() as u32).collect();
    fn root(parent: &mut [u32], mut v: u32) -> u32 {
        while parent[v as usize] != v {
            parent[v as usize] = parent[parent[v as usize] as usize];
            v = parent[v as usize];
        }
        v
    }
    for t in &m.triangles {
        let a = root(&mut parent, t[0]);
        for &v in &t[1..] {
            let b = root(&mut parent, v);
            parent[b as usize] = a;
        }
    }
    let used: std::collections::BTreeSet<u32> = m
        .triangles
        .iter()
        .map(|t| root(&mut parent, t[0]))
        .collect();
    used.len()
}

#[test]
fn fused_variants_are_one_closed_outward_surface_with_every_part() {
    let fused: Vec<&'static Category> = CATEGORIES
        .iter()
        .filter(|c| matches!(c.name, "mug" | "chair" | "lamp"))
        .collect();
    assert_eq!(fused.len(), 3);
    for c in fused {
        for seed in SEEDS {
            let what = format!("fused {} seed {seed}", c.name);
            let obj = generate_fused(c, &mut Rng::from_u64(seed)).unwrap();
            obj.mesh.validate().unwrap();
            super::prim::tests::assert_closed(&obj.mesh);
            assert_eq!(shells(&obj.mesh), 1, "{what}: not one piece");
            assert!(obj.mesh.signed_volume() > 0.0, "{what}: inside out");
            assert!(
                obj.mesh.triangle_areas().iter().all(|&a| a > 0.0),
                "{what}: zero-area face"
            );
            let areas = part_areas(&obj);
            let total: f64 = areas.iter().sum();
            // Every part but those a fused variant leaves out: the chair's arms (label 4) and
            // the lamp's canopy (label 3).
            for (l, area) in areas.iter().enumerate().skip(1) {
                if (c.name, l) == ("lamp", 3) || (c.name, l) == ("chair", 4) {
                    assert_eq!(*area, 0.0, "{what}");
                    continue;
                }
                assert!(
                    area / total >= 0.02,
                    "{what}: part {l} has {:.4}",
                    area / total
                );
            }
        }
    }
    assert!(generate_fused(&CATEGORIES[0], &mut Rng::from_u64(1)).is_none());
}

/// Regression: the fused mug's handle once swung into the cup instead of out of it, so
/// every grasp on it met the body's wall first.
#[test]
fn fused_mug_handle_bulges_out_of_the_body() {
    let mug = CATEGORIES.iter().find(|c| c.name == "mug").unwrap();
    for seed in SEEDS {
        let obj = generate_fused(mug, &mut Rng::from_u64(seed)).unwrap();
        let m = &obj.mesh;
        let points = |label: u8| {
            m.triangles
                .iter()
                .zip(&obj.face_labels)
                .filter(move |(_, l)| **l == label)
                .flat_map(|(t, _)| t.iter().map(|&v| m.vertices[v as usize]))
        };
        // The body is a lathe about the y axis: its vertices' mean lies on that axis.
        let n = points(2).count() as f64;
        let (cx, cz) = points(2).fold((0.0, 0.0), |(x, z), p| (x + p[0] as f64, z + p[2] as f64));
        let radial =
            |p: [f32; 3]| ((p[0] as f64 - cx / n).powi(2) + (p[2] as f64 - cz / n).powi(2)).sqrt();
        let body_r = points(2).map(radial).fold(0.0, f64::max);
        let handle_in = points(1).map(radial).fold(f64::INFINITY, f64::min);
        let handle_out = points(1).map(radial).fold(0.0, f64::max);
        assert!(
            handle_in > 0.98 * body_r,
            "seed {seed}: handle reaches r {handle_in} inside {body_r}"
        );
        assert!(
            handle_out > 1.3 * body_r,
            "seed {seed}: handle only reaches {handle_out}"
        );
    }
}
