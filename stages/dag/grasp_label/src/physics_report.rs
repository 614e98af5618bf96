//! The measurements behind docs/decisions/0051-contact-physics.md, as ignored tests that print
//! (never timed asserts): the closed-form cases of `physics_tests` and the cost of a label
//! trial, for today's solver settings and the candidates. Run with
//! `cargo test --release -p langshape-grasp-label physics_report -- --ignored --nocapture`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use langshape_geometry::gripper::GripperConfig;
use langshape_geometry::{Mesh, Pose, Similarity};
use nalgebra::Vector3;

use crate::physics_tests::{
    CUBE_HALF_M, SLAB_HALF_M, coulomb_thresholds_kg, creep_cases_m, grasp, torque_case,
};
use crate::{LabelParams, TrialParams, TrialScene, decompose};

/// The solver settings compared: (name, impratio, noslip iterations, timestep).
fn candidates() -> Vec<(&'static str, TrialParams)> {
    let with = |impratio: f64, noslip: u32, dt: f64| TrialParams {
        impratio,
        noslip_iterations: noslip,
        timestep_s: dt,
        ..TrialParams::default()
    };
    let all = vec![
        ("before (impratio 1, noslip 0)", with(1.0, 0, 0.002)),
        ("impratio 10", with(10.0, 0, 0.002)),
        ("impratio 10, noslip 1", with(10.0, 1, 0.002)),
        ("impratio 10, noslip 2", with(10.0, 2, 0.002)),
        ("impratio 10, noslip 5", with(10.0, 5, 0.002)),
        ("impratio 30, noslip 5", with(30.0, 5, 0.002)),
        ("impratio 100", with(100.0, 0, 0.002)),
        ("impratio 300", with(300.0, 0, 0.002)),
        ("impratio 1000", with(1000.0, 0, 0.002)),
        ("impratio 1, timestep 1 ms", with(1.0, 0, 0.001)),
        (
            "impratio 100, multiccd off",
            TrialParams {
                multi_point_contacts: false,
                ..with(100.0, 0, 0.002)
            },
        ),
        ("default", TrialParams::default()),
    ];
    // PHYSICS_REPORT_ONLY=substring limits the run to matching candidates.
    match std::env::var("PHYSICS_REPORT_ONLY") {
        Ok(only) => all.into_iter().filter(|(n, _)| n.contains(&only)).collect(),
        Err(_) => all,
    }
}

/// "0.123 kg (+1.2%)", or why there is no threshold.
fn relative(simulated: &Result<f64, String>, analytic: f64) -> String {
    match simulated {
        Ok(s) => format!("{s:.3} kg ({:+.1}%)", (s / analytic - 1.0) * 100.0),
        Err(e) => format!("none ({e})"),
    }
}

#[test]
#[ignore = "prints the decision record's physics measurements (about a minute per candidate)"]
fn physics_report_closed_form_cases() {
    for (name, t) in candidates() {
        eprintln!("== {name}: {t:?}");
        for mu in [0.3, 0.6, 1.0] {
            let (analytic, simulated) = coulomb_thresholds_kg(&t, mu);
            eprintln!(
                "coulomb mu {mu}: simulated {}, analytic {analytic:.3} kg",
                relative(&simulated, analytic)
            );
        }
        let c = torque_case(&t);
        eprintln!(
            "torque: simulated {}, analytic {:.3} kg, lever {:.4} m, capacity {:.3} N m, \
             points {:?}, normal {:.2?} N, bite {:.1} mm, palm short of the grasp by {:.1} mm \
             when closing began",
            relative(&c.simulated_kg, c.analytic_kg),
            c.analytic_kg,
            c.lever_m,
            c.capacity_nm,
            c.points,
            c.normal_n,
            c.bite_m * 1e3,
            c.approach_lag_m * 1e3
        );
        for (case, rec) in creep_cases_m(&t) {
            eprintln!(
                "creep {case}: {:.3} mm over the 2 s hold (slip {:.3} mm, turn {:.4} rad, \
                 {} steps without contact); penetration grip {:.3} mm, closing impact {:.3} mm",
                rec.creep_m * 1e3,
                rec.slip_m * 1e3,
                rec.rotation_rad,
                rec.no_contact_steps,
                rec.grip_penetration_m * 1e3,
                rec.close_penetration_m * 1e3
            );
        }
    }
}

/// A procedural mug at 0.12 m (as in `tests.rs`).
fn mug() -> Mesh {
    let cat = langshape_schema::category_by_name("mug").unwrap();
    let obj = langshape_source::generate::procedural_tree_object(7, cat, 0);
    let ext = obj.mesh.aabb().extents();
    let s = 0.12 / ext.iter().cloned().fold(0.0, f64::max);
    obj.mesh.transformed(&Similarity::from_scaling(s))
}

/// Grasps around an object's centre: top-down and tilted approaches, offsets up to 2.4 cm.
fn grasps_around(centre: [f64; 3], n: usize) -> Vec<Pose> {
    (0..n)
        .map(|i| {
            let a = i as f64 * 0.5;
            let approach = Vector3::new(0.3 * a.sin(), -1.0, 0.3 * a.cos()).normalize();
            let closing = approach.cross(&Vector3::z()).normalize();
            let off = i as f64 - n as f64 / 2.0;
            grasp(
                [
                    centre[0] + 0.004 * off,
                    centre[1],
                    centre[2] + 0.002 * i as f64,
                ],
                approach,
                closing,
            )
        })
        .collect()
}

#[test]
#[ignore = "prints the cost of a label trial per candidate (seconds per candidate)"]
fn physics_report_trial_cost() {
    let base = LabelParams::default();
    let objects = [
        (
            "cube",
            decompose(
                &langshape_geometry::shapes::box_mesh(CUBE_HALF_M),
                &base.vhacd,
            )
            .unwrap(),
            grasps_around([0.0; 3], 24),
            0.08,
        ),
        (
            "mug",
            decompose(&mug(), &base.vhacd).unwrap(),
            grasps_around([0.0, 0.04, 0.0], 24),
            0.085,
        ),
        (
            "slab",
            decompose(
                &langshape_geometry::shapes::box_mesh(SLAB_HALF_M),
                &base.vhacd,
            )
            .unwrap(),
            (0..24)
                .map(|i| {
                    grasp(
                        [-0.2 + 0.4 * i as f64 / 23.0, 0.02, 0.0],
                        -Vector3::y(),
                        Vector3::z(),
                    )
                })
                .collect(),
            0.04,
        ),
    ];
    for (name, t) in candidates() {
        let params = LabelParams {
            trial: t,
            ..base.clone()
        };
        let (mut trials, mut secs, mut steps, mut ok, mut slip) = (0u32, 0.0, 0u64, 0u32, 0.0);
        // Per object, + for a held grasp and - for a failed one, to see which trials flip.
        let mut held = String::new();
        for (object, d, poses, w) in &objects {
            let scene = TrialScene::new(
                d,
                crate::scene::mass_from_density(d, 150.0),
                &GripperConfig::default(),
                &params,
            )
            .unwrap();
            let mut data = scene.make_data().unwrap();
            // Best of three passes: the machine is shared.
            let mut best = f64::INFINITY;
            let mut outs = Vec::new();
            for _ in 0..3 {
                let t0 = std::time::Instant::now();
                outs = poses
                    .iter()
                    .map(|p| scene.run_trial(&mut data, p, *w))
                    .collect();
                best = best.min(t0.elapsed().as_secs_f64());
            }
            secs += best;
            trials += outs.len() as u32;
            held += &format!(" {object} ");
            held.extend(outs.iter().map(|o| if o.success { '+' } else { '-' }));
            for o in &outs {
                steps += u64::from(o.steps);
                if o.success {
                    ok += 1;
                    slip += o.slip_m;
                }
            }
        }
        eprintln!(
            "{name}: {:.3} ms per trial, {:.0} steps per trial, {:.1} us per step, success {ok}/{trials}, \
             mean slip of held grasps {:.2} mm;{held}",
            secs / f64::from(trials) * 1e3,
            steps as f64 / f64::from(trials),
            secs / steps as f64 * 1e6,
            slip / f64::from(ok.max(1)) * 1e3,
        );
    }
}

#[test]
#[ignore = "prints the grip of a slab at the full protocol (lift and shake) per candidate"]
fn physics_report_slab_trials() {
    // The label trial itself on the slab gripped at growing distances from its centre.
    let base = LabelParams::default();
    let mu = base.friction;
    for (name, t) in candidates() {
        let mut line = format!("{name}:");
        for m in [0.05, 0.1, 0.2] {
            let scene = crate::physics_tests::block_scene(SLAB_HALF_M, m, mu, &t);
            let mut data = scene.make_data().unwrap();
            for x in [0.05, 0.1, 0.15, 0.2] {
                let g = grasp([x, SLAB_HALF_M[1] - 0.01, 0.0], -Vector3::y(), Vector3::z());
                let o = scene.run_trial(&mut data, &g, 0.04);
                line += &format!(" {m}kg@{x}:{}", if o.success { "held" } else { "lost" });
            }
        }
        eprintln!("{line}");
    }
}

#[test]
#[ignore = "prints the mass and size of procedural laptops and tables at the dataset's scale"]
fn physics_report_laptop_and_table_masses() {
    let density_kg_m3 = 150.0;
    for name in ["laptop", "table"] {
        let cat = langshape_schema::category_by_name(name).unwrap();
        for i in 0..6 {
            let obj = langshape_source::generate::procedural_tree_object(2026, cat, i);
            // The middle of the manifest's longest-side range (0.25-0.35 m, 0.20-0.40 m).
            let ext = obj.mesh.aabb().extents();
            let s = 0.30 / ext.iter().cloned().fold(0.0, f64::max);
            let mesh = obj.mesh.transformed(&Similarity::from_scaling(s));
            let e = mesh.aabb().extents();
            let mass_kg = mesh.signed_volume().abs() * density_kg_m3;
            eprintln!(
                "{name} {i}: {:.3} x {:.3} x {:.3} m, scale {s:.3}, mass {mass_kg:.3} kg, \
                 weight torque at half the longest side {:.3} N m",
                e[0],
                e[1],
                e[2],
                mass_kg * crate::physics_tests::G_M_S2 * 0.15
            );
        }
    }
}
