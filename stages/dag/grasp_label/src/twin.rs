//! The trial's analytic twin: a quasi-static check of one grasp at the set grip force, in the
//! spirit of dex-net's wrench resistance. Each pad is a soft finger on the patch of the object's
//! surface it lands on: it resists a tangential force t and a twist m about its normal while
//! (t / (mu F))^2 + (m / (mu F r))^2 <= 1, with r the patch's torsion radius (the distance from
//! its centre to its corners, where MuJoCo's multi-point contacts sit, so mu F r is the trial's
//! lever-arm torsion); a moment about an axis in the pad's plane is taken first by its normal
//! force shifting across the patch (up to F times the patch's half extent), the rest by
//! opposite tangential forces on the two pads. The load is the object's gravity wrench plus its inertia at the lift's
//! and the shake's peak accelerations. The margin is 1 minus the worst pad's use of its limit:
//! positive where the grasp should hold. No simulation: the surface, the mass properties and
//! the protocol's peaks are all it reads (docs/decisions/0059-the-default-jaw-is-a-2f-85.md).

use langshape_geometry::Pose;
use langshape_geometry::gripper::GripperConfig;
pub use nalgebra::Point3;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::params::LabelParams;

/// How deep below the first point a pad meets the patch reaches, metres: the pad's squeeze
/// into a soft contact plus the sampling's spacing.
const PATCH_DEPTH_M: f64 = 0.0015;
/// Margins are floored here (a twist on a point contact has no finite use).
const MARGIN_FLOOR: f64 = -100.0;
/// The smallest lever between the two patches, metres.
const MIN_WIDTH_M: f64 = 1e-3;

/// The constraint that limits a grasp in the twin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TwinLimit {
    /// Sliding: the tangential load is the larger share of the worst pad's limit.
    Force,
    /// Twisting about a pad's normal is the larger share.
    Torque,
    /// A pad finds no surface to land on inside its footprint.
    NoContact,
}

impl TwinLimit {
    /// The snake_case name, as written in `grasp_labels.twin_limit`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Force => "force",
            Self::Torque => "torque",
            Self::NoContact => "no_contact",
        }
    }
}

/// The twin's verdict on one grasp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwinVerdict {
    /// 1 - the worst pad's use of its friction limit over the load cases (floored at -100).
    pub margin: f64,
    /// What limits it.
    pub limit: TwinLimit,
}

/// What the twin knows of an object: its mass properties as simulated and its surface.
#[derive(Debug, Clone)]
pub struct TwinObject {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass, object frame, metres.
    pub com_m: Vector3<f64>,
    /// Inertia about the centre of mass, object frame axes, kg m^2.
    pub inertia_kg_m2: Matrix3<f64>,
    /// Up (against gravity), object frame, unit.
    pub up: Vector3<f64>,
    /// Points on the object's surface, object frame, metres.
    pub surface_m: Vec<Point3<f64>>,
}

/// The patch one pad lands on: its centre, half extents along the pad's x and z, and torsion
/// radius, grasp frame.
#[derive(Debug, Clone, Copy)]
struct Patch {
    centre: Vector3<f64>,
    half_x_m: f64,
    half_z_m: f64,
    radius_m: f64,
}

/// The pad's patch: footprint points (grasp frame) on the pad's side, within
/// [`PATCH_DEPTH_M`] of the first one the closing pad meets. `sign` is -1 for the left pad
/// (it closes towards +y), +1 for the right.
fn patch(points: &[Vector3<f64>], sign: f64) -> Option<Patch> {
    let first = points
        .iter()
        .filter(|p| p.y * sign >= 0.0)
        .map(|p| p.y * sign)
        .fold(f64::NEG_INFINITY, f64::max);
    if !first.is_finite() {
        return None;
    }
    let (mut lo, mut hi) = (
        Vector3::repeat(f64::INFINITY),
        Vector3::repeat(f64::NEG_INFINITY),
    );
    for p in points
        .iter()
        .filter(|p| p.y * sign >= 0.0 && p.y * sign >= first - PATCH_DEPTH_M)
    {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let half = 0.5 * (hi - lo);
    Some(Patch {
        centre: 0.5 * (lo + hi),
        half_x_m: half.x,
        half_z_m: half.z,
        radius_m: (half.x * half.x + half.z * half.z).sqrt(),
    })
}

/// One pad's use of its limit under tangential force `t` and twist `m`, and whether the twist
/// is the larger share.
fn pad_use(t: f64, m: f64, mu_f: f64, radius_m: f64) -> (f64, bool) {
    let shear = (t / mu_f).powi(2);
    let twist = if radius_m > 0.0 {
        (m / (mu_f * radius_m)).powi(2)
    } else if m.abs() > 1e-12 {
        f64::INFINITY
    } else {
        0.0
    };
    ((shear + twist).sqrt(), twist > shear)
}

/// The twin of the grasp `object_from_grasp` opened to `open_width_m`.
pub fn twin(
    object: &TwinObject,
    object_from_grasp: &Pose,
    open_width_m: f64,
    gripper: &GripperConfig,
    params: &LabelParams,
) -> TwinVerdict {
    let grasp_from_object = object_from_grasp.inverse();
    let (x_lo, x_hi) = (
        gripper.finger_bite_m - gripper.finger_length_m,
        gripper.finger_bite_m,
    );
    let half_z = 0.5 * gripper.finger_width_m;
    let half_y = 0.5 * open_width_m.min(gripper.max_opening_m);
    let footprint: Vec<Vector3<f64>> = object
        .surface_m
        .iter()
        .map(|p| (grasp_from_object * p).coords)
        .filter(|q| (x_lo..=x_hi).contains(&q.x) && q.z.abs() <= half_z && q.y.abs() <= half_y)
        .collect();
    let (Some(left), Some(right)) = (patch(&footprint, -1.0), patch(&footprint, 1.0)) else {
        return TwinVerdict {
            margin: -1.0,
            limit: TwinLimit::NoContact,
        };
    };
    let rot: UnitQuaternion<f64> = grasp_from_object.rotation;
    let com = rot * object.com_m + grasp_from_object.translation.vector;
    let up = rot * object.up;
    let r_mat = rot.to_rotation_matrix();
    let inertia = r_mat.matrix() * object.inertia_kg_m2 * r_mat.matrix().transpose();
    let centre = 0.5 * (left.centre + right.centre);
    let lever = com - centre;
    let width = (right.centre.y - left.centre.y).abs().max(MIN_WIDTH_M);
    let t = &params.trial;
    let (g, m) = (9.81, object.mass_kg);
    let mu_f = params.friction * gripper.grip_force_n;
    let alpha = t.shake_peak_angular_acceleration_rad_s2();
    // Load cases: (linear acceleration of the centre of mass, angular acceleration), grasp
    // frame. The shake turns the hand about axes through the grasp origin.
    let mut cases = vec![(up * t.lift_peak_acceleration_m_s2(), Vector3::zeros())];
    if t.shake_amplitude_rad > 0.0 && t.shake_cycles > 0 {
        for axis in [Vector3::z(), Vector3::x()] {
            for s in [-1.0, 1.0] {
                let a = axis * (s * alpha);
                cases.push((a.cross(&com), a));
            }
        }
    }
    let mut worst = (f64::NEG_INFINITY, false);
    // Moments about the pad plane's axes are first taken by the pads' normal forces shifting
    // across their patches (F times the patch's half extent, per pad); only the rest needs
    // opposite tangential forces on the two pads, a couple over the width.
    let f_n = gripper.grip_force_n;
    let tilt_x = f_n * (left.half_z_m + right.half_z_m);
    let tilt_z = f_n * (left.half_x_m + right.half_x_m);
    let beyond = |t: f64, cap: f64| t.signum() * (t.abs() - cap).max(0.0);
    for (a_com, alpha) in cases {
        // What the pads must supply for the object to move with the hand.
        let f = m * (a_com + up * g);
        let full = lever.cross(&f) + inertia * alpha;
        let tau = Vector3::new(beyond(full.x, tilt_x), full.y, beyond(full.z, tilt_z));
        let pads = [
            (
                f.x / 2.0 + tau.z / width,
                f.z / 2.0 - tau.x / width,
                left.radius_m,
            ),
            (
                f.x / 2.0 - tau.z / width,
                f.z / 2.0 + tau.x / width,
                right.radius_m,
            ),
        ];
        for (fx, fz, radius) in pads {
            let u = pad_use(fx.hypot(fz), tau.y / 2.0, mu_f, radius);
            if u.0 > worst.0 {
                worst = u;
            }
        }
    }
    TwinVerdict {
        margin: (1.0 - worst.0).max(MARGIN_FLOOR),
        limit: if worst.1 {
            TwinLimit::Torque
        } else {
            TwinLimit::Force
        },
    }
}

impl crate::TrialScene {
    /// The twin's view of this scene's object: its simulated mass properties (the compiled
    /// model's) and `surface_m`, points on its surface in the object frame.
    pub fn twin_object(&self, surface_m: Vec<Point3<f64>>) -> TwinObject {
        let m = self.model();
        let b = self.ids.object_body;
        let [px, py, pz] = m.body_ipos()[b];
        let [qw, qx, qy, qz] = m.body_iquat()[b];
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qw, qx, qy, qz));
        let r = q.to_rotation_matrix();
        let principal = Matrix3::from_diagonal(&Vector3::from(m.body_inertia()[b]));
        TwinObject {
            mass_kg: m.body_mass()[b],
            com_m: Vector3::new(px, py, pz),
            inertia_kg_m2: r.matrix() * principal * r.matrix().transpose(),
            up: self.up,
            surface_m,
        }
    }

    /// The twin of one grasp in this scene, with the scene's gripper and parameters.
    pub fn twin(
        &self,
        object: &TwinObject,
        object_from_grasp: &Pose,
        open_width_m: f64,
    ) -> TwinVerdict {
        twin(
            object,
            object_from_grasp,
            open_width_m,
            &self.gripper,
            &self.params,
        )
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use nalgebra::{Isometry3, Rotation3, Translation3};

    /// Points on the faces of a box of half extents `h`, every `step_m`.
    fn box_surface(h: [f64; 3], step_m: f64) -> Vec<Point3<f64>> {
        let mut out = Vec::new();
        let n = |e: f64| (2.0 * e / step_m).ceil() as i32;
        for axis in 0..3 {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            for i in 0..=n(h[u]) {
                for j in 0..=n(h[v]) {
                    for s in [-1.0, 1.0] {
                        let mut p = [0.0; 3];
                        p[axis] = s * h[axis];
                        p[u] = -h[u] + 2.0 * h[u] * i as f64 / n(h[u]) as f64;
                        p[v] = -h[v] + 2.0 * h[v] * j as f64 / n(h[v]) as f64;
                        out.push(Point3::from(p));
                    }
                }
            }
        }
        out
    }

    fn top_down(at: [f64; 3], closing: Vector3<f64>) -> Pose {
        let x = -Vector3::y();
        let z = x.cross(&closing);
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, closing, z]));
        Isometry3::from_parts(
            Translation3::new(at[0], at[1], at[2]),
            UnitQuaternion::from_rotation_matrix(&r),
        )
    }

    fn object(h: [f64; 3], mass_kg: f64) -> TwinObject {
        TwinObject {
            mass_kg,
            com_m: Vector3::zeros(),
            inertia_kg_m2: Matrix3::from_diagonal(&Vector3::new(
                mass_kg / 3.0 * (h[1] * h[1] + h[2] * h[2]),
                mass_kg / 3.0 * (h[0] * h[0] + h[2] * h[2]),
                mass_kg / 3.0 * (h[0] * h[0] + h[1] * h[1]),
            )),
            up: Vector3::y(),
            surface_m: box_surface(h, 0.001),
        }
    }

    #[test]
    fn a_centred_cube_fails_at_the_coulomb_limit_and_no_sooner() {
        // Top-down on a 5 cm cube: the load is pure shear, m (g + a) over 2 mu F.
        let h = [0.025; 3];
        let params = LabelParams {
            trial: crate::TrialParams {
                shake_cycles: 0,
                ..crate::TrialParams::default()
            },
            ..LabelParams::default()
        };
        let g = GripperConfig::default();
        let limit_kg = 2.0 * params.friction * g.grip_force_n
            / (9.81 + params.trial.lift_peak_acceleration_m_s2());
        let pose = top_down([0.0, 0.015, 0.0], Vector3::x());
        for (share, holds) in [(0.95, true), (1.05, false)] {
            let v = twin(&object(h, share * limit_kg), &pose, 0.07, &g, &params);
            assert_eq!(v.margin > 0.0, holds, "{share}: {v:?}");
            assert_eq!(v.limit, TwinLimit::Force);
            assert!((v.margin - (1.0 - share)).abs() < 1e-6, "{v:?}");
        }
    }

    #[test]
    fn a_slab_gripped_off_centre_is_limited_by_torque_at_mu_f_r() {
        // A 44 x 6 x 2 cm slab gripped across its thickness 20 cm from its centre: the lift
        // twists it about the pads' normal with m (g + a) d; the two pads resist 2 mu F r with
        // r the corner distance of each patch (the 25.5 mm pad over the top 20 mm of the
        // slab's face: half extents 12.75 and 10 mm).
        let h = [0.22, 0.03, 0.01];
        let g = GripperConfig::default();
        let params = LabelParams {
            trial: crate::TrialParams {
                shake_cycles: 0,
                ..crate::TrialParams::default()
            },
            ..LabelParams::default()
        };
        let pose = top_down([0.2, 0.02, 0.0], Vector3::z());
        let r = (0.01275f64.powi(2) + 0.01f64.powi(2)).sqrt();
        let limit_kg = 2.0 * params.friction * g.grip_force_n * r
            / ((9.81 + params.trial.lift_peak_acceleration_m_s2()) * 0.2);
        // Within the surface sampling's resolution (1 mm) of the closed form.
        for (share, holds) in [(0.9, true), (1.1, false)] {
            let v = twin(&object(h, share * limit_kg), &pose, 0.04, &g, &params);
            assert_eq!(v.limit, TwinLimit::Torque, "{share}: {v:?}");
            assert_eq!(v.margin > 0.0, holds, "{share}: {v:?}");
        }
        // The shake adds no load here: about the slab's long axis and about the vertical, its
        // inertia loads the pads' tilt and the jaw's closing axis, not their twist.
        let shaken = twin(
            &object(h, 0.5 * limit_kg),
            &pose,
            0.04,
            &g,
            &LabelParams::default(),
        );
        let still = twin(&object(h, 0.5 * limit_kg), &pose, 0.04, &g, &params);
        assert!(shaken.margin <= still.margin, "{shaken:?} vs {still:?}");
    }

    #[test]
    fn a_grasp_beside_the_object_has_no_contact() {
        let h = [0.025; 3];
        let pose = top_down([0.2, 0.0, 0.0], Vector3::x());
        let v = twin(
            &object(h, 0.1),
            &pose,
            0.07,
            &GripperConfig::default(),
            &LabelParams::default(),
        );
        assert_eq!(v.limit, TwinLimit::NoContact);
        assert!(v.margin < 0.0);
    }
}
