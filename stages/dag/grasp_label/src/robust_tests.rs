//! Robust trials against the nominal trial and against the Coulomb limit they perturb.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use langshape_geometry::rng::Rng;

use crate::physics_tests::{
    CUBE_HALF_M, G_M_S2, block_scene, cube_grasp, grip_force_n, lift_peak_acceleration_m_s2,
};
use crate::{Perturbation, RobustParams, TrialParams};

/// The analytic Coulomb limit of the 5 cm cube in the trial's lift at friction `mu`, kg.
fn coulomb_limit_kg(t: &TrialParams, mu: f64) -> f64 {
    let force_n = grip_force_n();
    2.0 * mu * force_n / (G_M_S2 + lift_peak_acceleration_m_s2(t))
}

#[test]
fn an_unperturbed_robust_trial_is_the_nominal_trial_even_after_a_perturbed_one() {
    let t = TrialParams::default();
    let scene = block_scene(CUBE_HALF_M, 0.3, 0.6, &t);
    let mut data = scene.make_data().unwrap();
    let nominal = scene.run_trial(&mut data, &cube_grasp(), 0.07);
    let mut w = scene.robust_worker().unwrap();
    let none = Perturbation::none();
    let first = scene
        .run_perturbed(&mut w, &cube_grasp(), 0.07, &none)
        .unwrap();
    assert_eq!(first, nominal);
    let heavy = Perturbation {
        mass_scale: 1.3,
        friction_scale: 0.75,
        com_offset_m: [0.003, -0.002, 0.001],
        ..Perturbation::none()
    };
    let perturbed = scene
        .run_perturbed(&mut w, &cube_grasp(), 0.07, &heavy)
        .unwrap();
    assert_ne!(perturbed, nominal, "the perturbation changed nothing");
    let again = scene
        .run_perturbed(&mut w, &cube_grasp(), 0.07, &none)
        .unwrap();
    assert_eq!(
        again, nominal,
        "the perturbation leaked into the next trial"
    );
}

#[test]
fn perturbed_mass_and_friction_cross_the_coulomb_limit_where_the_formula_says() {
    let t = TrialParams::default();
    let mu = 0.6;
    let limit_kg = coulomb_limit_kg(&t, mu);
    // Nominal at 40% of the limit: it holds, also through the shake.
    let mass_kg = 0.4 * limit_kg;
    let scene = block_scene(CUBE_HALF_M, mass_kg, mu, &t);
    let mut w = scene.robust_worker().unwrap();
    let run = |w: &mut _, p: &Perturbation| {
        scene
            .run_perturbed(w, &cube_grasp(), 0.07, p)
            .unwrap()
            .success
    };
    assert!(run(&mut w, &Perturbation::none()), "nominal at 0.4 x limit");
    // 3.5x the mass is 1.4x the limit: friction cannot carry it.
    let heavy = Perturbation {
        mass_scale: 3.5,
        ..Perturbation::none()
    };
    assert!(!run(&mut w, &heavy), "1.4 x the limit held");
    // A quarter of the friction puts the limit at 0.25 x: 0.4 x no longer holds.
    let slippery = Perturbation {
        friction_scale: 0.25,
        ..Perturbation::none()
    };
    assert!(
        !run(&mut w, &slippery),
        "0.4 x the limit held at a quarter of the friction"
    );
    // Within the limit on both counts (1.5x mass, 0.8x friction: 0.6 of 0.8 x the limit).
    let both = Perturbation {
        mass_scale: 1.5,
        friction_scale: 0.8,
        ..Perturbation::none()
    };
    assert!(run(&mut w, &both), "0.75 x the perturbed limit failed");
}

#[test]
fn perturbations_stay_in_their_bounds_and_repeat_for_a_seed() {
    let p = RobustParams::default();
    let mut a = Rng::from_u64(7);
    let mut b = Rng::from_u64(7);
    let mut largest = [0.0f64; 5];
    for _ in 0..2000 {
        let x = Perturbation::draw(&mut a, &p);
        assert_eq!(x, Perturbation::draw(&mut b, &p));
        let t = x.grasp_from_executed.translation.vector;
        let angle = x.grasp_from_executed.rotation.angle();
        let com = x.com_offset_m.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let got = [
            t.amax(),
            angle,
            (x.friction_scale - 1.0).abs(),
            (x.mass_scale - 1.0).abs(),
            com,
        ];
        let bound = [
            p.pose_m,
            p.pose_rad,
            p.friction_share,
            p.mass_share,
            p.com_m,
        ];
        for k in 0..5 {
            assert!(got[k] <= bound[k] + 1e-12, "{k}: {} > {}", got[k], bound[k]);
            largest[k] = largest[k].max(got[k] / bound[k]);
        }
    }
    // Uniform draws come close to every bound.
    assert!(largest.iter().all(|&l| l > 0.95), "{largest:?}");
}

#[test]
fn robust_params_reject_out_of_range_values_by_name() {
    let bad = RobustParams {
        mass_share: 1.5,
        ..RobustParams::default()
    };
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("robust.mass_share"), "{e}");
    assert!(RobustParams::default().validate().is_ok());
}
