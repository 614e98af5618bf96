//! Contact physics of the trial scene (the default jaw, the crate's own scene and protocol code)
//! against closed-form mechanics, never against earlier simulator output: the Coulomb limit of
//! a lifted box, the torque limit of a slab gripped off its centre of mass, creep of a held
//! grasp and pad penetration under the grip force. Decision record:
//! docs/decisions/0051-contact-physics.md.
//!
//! Formulas (F = one pad's normal force, the gripper's set grip force at any width; mu =
//! sliding friction; g = 9.81 m/s^2):
//! - Lift: the palm follows h s(t / T) with the minimum-jerk s(u) = 10u^3 - 15u^4 + 6u^5, so
//!   its acceleration h (60u - 180u^2 + 120u^3) / T^2 peaks at u = 1/2 -+ sqrt(3)/6:
//!   a_max = 10 / sqrt(3) h / T^2.
//! - Coulomb: two pads hold a box of mass m through the lift iff 2 mu F >= m (g + a_max).
//! - Grip force: the jaw's velocity servo is clamped at F; once the pads stop on the object
//!   it pushes at the clamp, so each pad squeezes F whatever the width.
//! - Torque: with condim 3 (no torsional coefficient), a pad touching at N points (multiccd)
//!   at distances r_i from the patch centre, each carrying F / N, resists twisting only by the
//!   tangential force mu f_n at lever r_i: T_pad = sum_i (F / N) mu r_i. The slab holds iff
//!   T_left + T_right >= m g d, d = horizontal distance from its centre of mass to the patch.
//! - Shake: the hand turns A (sin wt - sin(2wt) / 2) about each axis, w = 2 pi / T: angular
//!   velocity and acceleration are zero at both ends of a cycle and the acceleration peaks at
//!   2.736 A w^2 (`TrialParams::shake_peak_angular_acceleration_rad_s2`).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use langshape_geometry::Pose;
use langshape_geometry::gripper::GripperConfig;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::probe::HoldRecord;
use crate::{LabelParams, TrialParams, TrialScene, decompose};

pub(crate) const G_M_S2: f64 = 9.81;
/// Held = the object's origin moved less than this in the palm frame after closing.
pub(crate) const SLIP_TOLERANCE_M: f64 = 0.001;
/// Held (torque case) = the slab turned less than this relative to the palm.
pub(crate) const PIVOT_TOLERANCE_RAD: f64 = 0.05;
/// A held grasp creeps less than this over a 2 s hold (issue 27).
const CREEP_LIMIT_M: f64 = 0.001;
/// Pads sink less than this into the object under the grip force (issue 27).
const PENETRATION_LIMIT_M: f64 = 0.001;
/// Simulated thresholds must lie within this share of the analytic ones.
const BAND: f64 = 0.1;
/// Halvings of the [0.5, 1.5] x analytic mass bracket: a 1.6% resolution.
const BISECTIONS: u32 = 6;

/// The 5 cm cube of the Coulomb case and the slab of the torque case (half extents, metres).
pub(crate) const CUBE_HALF_M: [f64; 3] = [0.025; 3];
pub(crate) const SLAB_HALF_M: [f64; 3] = [0.22, 0.03, 0.01];
/// The slab is gripped from above this far along x from its centre of mass.
pub(crate) const SLAB_GRIP_X_M: f64 = 0.2;

pub(crate) fn grasp(at: [f64; 3], approach: Vector3<f64>, closing: Vector3<f64>) -> Pose {
    let z = approach.cross(&closing);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[approach, closing, z]));
    Isometry3::from_parts(
        Translation3::new(at[0], at[1], at[2]),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// Top-down grasp of the cube's centre, closing along x: the lift pulls the cube along the
/// pads, away from the palm, so only friction holds it.
pub(crate) fn cube_grasp() -> Pose {
    grasp([0.0; 3], -Vector3::y(), Vector3::x())
}

/// Top-down grasp of the slab near its +x end, closing across its thickness (z): the pads'
/// normals are the axis its weight twists it about.
pub(crate) fn slab_grasp() -> Pose {
    grasp(
        [SLAB_GRIP_X_M, SLAB_HALF_M[1] - 0.01, 0.0],
        -Vector3::y(),
        Vector3::z(),
    )
}

/// The trial scene of a box of `mass_kg` with the default jaw.
pub(crate) fn block_scene(
    half_m: [f64; 3],
    mass_kg: f64,
    friction: f64,
    trial: &TrialParams,
) -> TrialScene {
    let params = LabelParams {
        friction,
        trial: trial.clone(),
        ..LabelParams::default()
    };
    let d = decompose(&langshape_geometry::shapes::box_mesh(half_m), &params.vhacd).unwrap();
    let scene = TrialScene::new(&d, mass_kg, &GripperConfig::default(), &params).unwrap();
    assert!(
        (scene.mass_kg - mass_kg).abs() <= 1e-9 * mass_kg,
        "{}",
        scene.mass_kg
    );
    scene
}

/// Closes on, lifts and holds `mass_kg` of the box; the jaw opens 2 cm wider than the box.
pub(crate) fn hold(
    half_m: [f64; 3],
    mass_kg: f64,
    friction: f64,
    trial: &TrialParams,
    pose: &Pose,
) -> HoldRecord {
    let scene = block_scene(half_m, mass_kg, friction, trial);
    let mut data = scene.make_data().unwrap();
    // The box's width along the (axis-aligned) closing axis.
    let closing = pose.rotation * Vector3::y();
    let width_m: f64 = (0..3).map(|k| 2.0 * half_m[k] * closing[k].abs()).sum();
    let rec = scene.run_close_lift_hold(&mut data, pose, width_m + 0.02);
    assert_eq!(rec.failure, None, "{rec:?}");
    rec
}

/// The protocol under test: `trial` with a hold of `hold_s`, optionally without the lift.
pub(crate) fn protocol(trial: &TrialParams, hold_s: f64, lift: bool) -> TrialParams {
    TrialParams {
        hold_time_s: hold_s,
        lift_height_m: if lift { trial.lift_height_m } else { 0.0 },
        ..trial.clone()
    }
}

/// Peak acceleration of the minimum-jerk lift, 10 / sqrt(3) h / T^2.
pub(crate) fn lift_peak_acceleration_m_s2(t: &TrialParams) -> f64 {
    t.lift_peak_acceleration_m_s2()
}

/// One pad's normal force: the default jaw's set grip force, at any width.
pub(crate) fn grip_force_n() -> f64 {
    GripperConfig::default().grip_force_n
}

/// The largest mass in `[lo, hi]` for which `held` is true, by bisection; `Err` with the
/// failing end when the sweep does not bracket the limit from both sides.
fn threshold_kg(lo: f64, hi: f64, held: impl Fn(f64) -> bool) -> Result<f64, String> {
    if !held(lo) {
        return Err(format!("not held at {lo:.3} kg, the bracket's light end"));
    }
    if held(hi) {
        return Err(format!("held at {hi:.3} kg, the bracket's heavy end"));
    }
    let (mut lo, mut hi) = (lo, hi);
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (lo + hi);
        if held(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// The Coulomb case at friction `mu`: (analytic, simulated) threshold masses, kg.
pub(crate) fn coulomb_thresholds_kg(trial: &TrialParams, mu: f64) -> (f64, Result<f64, String>) {
    let t = protocol(trial, 0.5, true);
    let force_n = grip_force_n();
    let analytic = 2.0 * mu * force_n / (G_M_S2 + lift_peak_acceleration_m_s2(&t));
    let held = |m: f64| hold(CUBE_HALF_M, m, mu, &t, &cube_grasp()).slip_m < SLIP_TOLERANCE_M;
    (analytic, threshold_kg(0.5 * analytic, 1.5 * analytic, held))
}

/// The torque capacity of one pad (N m) from its contact points (object frame) and normal
/// force, about the points' centroid and the closing axis `normal`.
pub(crate) fn pad_torque_capacity_nm(
    points_m: &[[f64; 3]],
    normal_n: f64,
    mu: f64,
    mu_torsion_m: f64,
    normal: &Vector3<f64>,
) -> f64 {
    let n = points_m.len() as f64;
    let c = points_m
        .iter()
        .fold(Vector3::zeros(), |a, p| a + Vector3::from(*p))
        / n;
    points_m
        .iter()
        .map(|p| {
            let r = Vector3::from(*p) - c;
            let r_m = (r - normal * r.dot(normal)).norm();
            normal_n / n * ((mu * r_m).powi(2) + mu_torsion_m.powi(2)).sqrt()
        })
        .sum()
}

/// What the torque case found: the analytic and simulated threshold masses, the grip's
/// lever and capacity, the pads' contact counts and normal forces.
#[derive(Debug)]
pub(crate) struct TorqueCase {
    pub analytic_kg: f64,
    pub simulated_kg: Result<f64, String>,
    pub lever_m: f64,
    pub capacity_nm: f64,
    pub points: [usize; 2],
    pub normal_n: [f64; 2],
    /// The patch's extent along the approach (the pads' bite into the slab), metres.
    pub bite_m: f64,
    /// How far the palm trailed the grasp pose when closing began, metres.
    pub approach_lag_m: f64,
}

/// The torque case: the slab held still (no lift) for 1 s at default friction.
pub(crate) fn torque_case(trial: &TrialParams) -> TorqueCase {
    let t = protocol(trial, 1.0, false);
    let mu = LabelParams::default().friction;
    // The patch: where the pads touch once closed (the collision geometry, not an outcome).
    let probe = hold(SLAB_HALF_M, 0.05, mu, &t, &slab_grasp());
    let force_n = grip_force_n();
    let closing = Vector3::z();
    let capacity_nm: f64 = probe
        .contacts
        .points_m
        .iter()
        .map(|p| pad_torque_capacity_nm(p, force_n, mu, t.torsional_friction_m, &closing))
        .sum();
    let all: Vec<Point3<f64>> = probe
        .contacts
        .points_m
        .iter()
        .flatten()
        .map(|p| Point3::from(*p))
        .collect();
    let centroid = all.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / all.len() as f64;
    // The box's centre of mass is its centre, the origin; gravity is -y and the closing axis z,
    // so the lever is the patch's x.
    let lever_m = centroid.x.abs();
    let analytic_kg = capacity_nm / (G_M_S2 * lever_m);
    let held =
        |m: f64| hold(SLAB_HALF_M, m, mu, &t, &slab_grasp()).rotation_rad < PIVOT_TOLERANCE_RAD;
    TorqueCase {
        analytic_kg,
        simulated_kg: threshold_kg(0.5 * analytic_kg, 1.5 * analytic_kg, held),
        lever_m,
        capacity_nm,
        points: [
            probe.contacts.points_m[0].len(),
            probe.contacts.points_m[1].len(),
        ],
        normal_n: probe.pad_normal_n,
        bite_m: SLAB_HALF_M[1] - all.iter().map(|p| p.y).fold(f64::INFINITY, f64::min),
        approach_lag_m: probe.approach_lag_m,
    }
}

/// Creep of held grasps over a 2 s hold, metres: the cube at 0.1 kg and at half and 90% of its
/// Coulomb limit (default friction), then the slab at half its torque limit.
pub(crate) fn creep_cases_m(trial: &TrialParams) -> Vec<(String, HoldRecord)> {
    let mu = LabelParams::default().friction;
    let t = protocol(trial, 2.0, true);
    let limit_kg = 2.0 * mu * grip_force_n() / (G_M_S2 + lift_peak_acceleration_m_s2(&t));
    let mut out = Vec::new();
    for m in [0.1, 0.5 * limit_kg, 0.9 * limit_kg] {
        let rec = hold(CUBE_HALF_M, m, mu, &t, &cube_grasp());
        out.push((format!("cube {m:.3} kg"), rec));
    }
    let torque = torque_case(trial);
    let m = 0.5 * torque.analytic_kg;
    let slab = protocol(trial, 2.0, false);
    out.push((
        format!("slab {m:.3} kg"),
        hold(SLAB_HALF_M, m, mu, &slab, &slab_grasp()),
    ));
    out
}

#[test]
fn lift_profile_peak_acceleration_is_10_over_sqrt3_h_over_t_squared() {
    // The trial's own minimum-jerk blend, differentiated twice numerically.
    let t = TrialParams::default();
    let du = 1e-4;
    let s = crate::params::min_jerk;
    let accel = |u: f64| {
        t.lift_height_m * (s(u + du) - 2.0 * s(u) + s(u - du)) / (du * t.lift_time_s).powi(2)
    };
    let a_max = lift_peak_acceleration_m_s2(&t);
    let peak = (1..1000)
        .map(|k| accel(k as f64 / 1000.0).abs())
        .fold(0.0, f64::max);
    assert!((peak - a_max).abs() < 2e-3 * a_max, "{peak} vs {a_max}");
    // It starts and ends at rest with no acceleration step.
    for u in [du, 1.0 - du] {
        assert!(accel(u).abs() < 1e-2 * a_max, "{u}: {}", accel(u));
    }
    assert!(
        (a_max - 4.330).abs() < 1e-3,
        "the documented 4.33 m/s^2: {a_max}"
    );
}

#[test]
fn the_squeeze_is_the_set_grip_force_at_any_width() {
    // Boxes 2, 5, 20, 50 and 80 mm wide across the jaw, closed on top-down by the trial
    // itself: the hold's mean normal force per pad is the set force within 5%.
    let t = TrialParams::default();
    let f = grip_force_n();
    for width_mm in [2.0, 5.0, 20.0, 50.0, 80.0] {
        let w = width_mm * 1e-3;
        let half = [0.5 * w, 0.025, 0.025];
        let scene = block_scene(half, 0.1, 0.6, &t);
        let mut data = scene.make_data().unwrap();
        let out = scene.run_trial(&mut data, &cube_grasp(), w + 0.02);
        let grip = out
            .grip_force_n
            .unwrap_or_else(|| panic!("{width_mm} mm: {out:?}"));
        eprintln!("{width_mm} mm: grip {grip:.2} N against {f:.2} N, {out:?}");
        assert!(out.success, "{width_mm} mm: {out:?}");
        assert!(
            (grip / f - 1.0).abs() < 0.05,
            "{width_mm} mm: {grip} N vs {f} N"
        );
    }
}

#[test]
fn a_centred_cube_moves_less_than_1_mm_sideways_while_the_jaw_closes() {
    // The coupled jaw closes both pads at once: the cube is met from both sides together.
    let t = TrialParams::default();
    let scene = block_scene(CUBE_HALF_M, 0.1, 0.6, &t);
    let mut data = scene.make_data().unwrap();
    let closing = cube_grasp().rotation * Vector3::y();
    let (mut worst, mut closed) = (0.0f64, false);
    let start = Vector3::zeros();
    let out = scene.run_trial_watching(&mut data, &cube_grasp(), 0.07, &mut |run| {
        if closed {
            return;
        }
        let p = Vector3::from(run.data.xpos()[scene.ids.object_body]);
        worst = worst.max((p - start).dot(&closing).abs());
        // The close is over once the pads squeeze at the grip force.
        closed = run.scene.jaw_at_force(run.data);
    });
    assert!(out.success, "{out:?}");
    eprintln!("sideways while closing: {:.3} mm", worst * 1e3);
    assert!(worst < 0.001, "{worst} m");
}

#[test]
fn coulomb_limit_of_a_lifted_box_is_2_mu_f_over_g_plus_a_max() {
    let t = TrialParams::default();
    let rec = hold(
        CUBE_HALF_M,
        0.5,
        0.6,
        &protocol(&t, 0.2, true),
        &cube_grasp(),
    );
    let f = grip_force_n();
    for n in rec.pad_normal_n {
        assert!((n - f).abs() < 0.02 * f, "{rec:?}");
    }
    for mu in [0.3, 0.6, 1.0] {
        let (analytic, simulated) = coulomb_thresholds_kg(&t, mu);
        let simulated = simulated.unwrap();
        eprintln!("mu {mu}: threshold {simulated:.3} kg, analytic {analytic:.3} kg");
        assert!(
            (simulated / analytic - 1.0).abs() < BAND,
            "mu {mu}: simulated {simulated} kg, analytic {analytic} kg"
        );
    }
}

#[test]
fn torque_limit_of_a_slab_gripped_off_centre_is_the_patch_coulomb_torque() {
    let t = TrialParams::default();
    let c = torque_case(&t);
    eprintln!("{c:?}");
    // Multi-point contacts: each pad touches the face at several points (the patch corners).
    assert!(c.points.iter().all(|&n| n >= 3), "{c:?}");
    let f = grip_force_n();
    for n in c.normal_n {
        assert!((n - f).abs() < 0.03 * f, "{c:?}");
    }
    assert!((c.lever_m - SLAB_GRIP_X_M).abs() < 0.005, "{c:?}");
    let simulated = c.simulated_kg.clone().unwrap();
    assert!(
        (simulated / c.analytic_kg - 1.0).abs() < BAND,
        "simulated {simulated} kg, analytic {} kg",
        c.analytic_kg
    );
    // Either side of the predicted limit: held at 0.9 of it, turned out of the grip at 1.1.
    let still = protocol(&t, 1.0, false);
    let mu = LabelParams::default().friction;
    let turned = |m: f64| hold(SLAB_HALF_M, m, mu, &still, &slab_grasp()).rotation_rad;
    let (below, above) = (turned(0.9 * c.analytic_kg), turned(1.1 * c.analytic_kg));
    eprintln!("0.9 x limit: {below:.4} rad, 1.1 x limit: {above:.4} rad");
    assert!(below < PIVOT_TOLERANCE_RAD, "{below}");
    assert!(above > PIVOT_TOLERANCE_RAD, "{above}");
}

#[test]
fn the_shake_peaks_at_its_documented_angular_acceleration_without_a_velocity_step() {
    // The palm's angular velocity through the trial of a held cube, differentiated per step.
    let t = TrialParams::default();
    let scene = block_scene(CUBE_HALF_M, 0.1, 0.6, &t);
    let mut data = scene.make_data().unwrap();
    let dt = t.timestep_s;
    let palm = scene.ids.palm_body;
    let mut omegas: Vec<Vector3<f64>> = Vec::new();
    let out = scene.run_trial_watching(&mut data, &cube_grasp(), 0.07, &mut |run| {
        let v = run.data.cvel()[palm];
        omegas.push(Vector3::new(v[0], v[1], v[2]));
    });
    assert!(out.success, "{out:?}");
    let alpha: Vec<f64> = omegas
        .windows(2)
        .map(|w| (w[1] - w[0]).norm() / dt)
        .collect();
    let peak = alpha.iter().copied().fold(0.0, f64::max);
    let documented = t.shake_peak_angular_acceleration_rad_s2();
    let top = omegas.iter().map(|w| w.norm()).fold(0.0, f64::max);
    eprintln!(
        "peak angular acceleration {peak:.1} rad/s^2 (documented {documented:.1}), peak angular velocity {top:.2} rad/s"
    );
    assert!(
        (peak / documented - 1.0).abs() < BAND,
        "{peak} vs {documented}"
    );
    // No step: the largest change of angular velocity in one step is the peak acceleration's.
    assert!(
        peak * dt < 0.05 * top,
        "a velocity step: {peak} rad/s^2 against {top} rad/s"
    );
    // At rest again at the hold.
    let last = omegas.last().map_or(0.0, |w| w.norm());
    assert!(last < 0.02 * top, "{last}");
}

#[test]
fn held_grasps_creep_less_than_1_mm_in_a_2_s_hold() {
    for (case, rec) in creep_cases_m(&TrialParams::default()) {
        eprintln!(
            "{case}: creep {:.3} mm, slip {:.3} mm",
            rec.creep_m * 1e3,
            rec.slip_m * 1e3
        );
        assert!(rec.creep_m < CREEP_LIMIT_M, "{case}: {rec:?}");
    }
}

#[test]
fn pads_sink_less_than_1_mm_under_the_grip_force() {
    let t = protocol(&TrialParams::default(), 0.5, true);
    let mu = LabelParams::default().friction;
    let limit_kg = 2.0 * mu * grip_force_n() / (G_M_S2 + lift_peak_acceleration_m_s2(&t));
    let cases = [
        ("cube 0.1 kg", hold(CUBE_HALF_M, 0.1, mu, &t, &cube_grasp())),
        (
            "cube at 90% of its limit",
            hold(CUBE_HALF_M, 0.9 * limit_kg, mu, &t, &cube_grasp()),
        ),
        (
            "slab 0.1 kg",
            hold(
                SLAB_HALF_M,
                0.1,
                mu,
                &protocol(&t, 0.5, false),
                &slab_grasp(),
            ),
        ),
    ];
    for (case, rec) in cases {
        eprintln!(
            "{case}: grip {:.3} mm, closing impact {:.3} mm",
            rec.grip_penetration_m * 1e3,
            rec.close_penetration_m * 1e3
        );
        assert!(
            rec.grip_penetration_m < PENETRATION_LIMIT_M,
            "{case}: {rec:?}"
        );
    }
}
