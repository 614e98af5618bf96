//! Where the table stops a closing-region hand: the fingertips' height above the table as
//! the hand is pushed in, the depth that brings them down to it, and the test that a part
//! lying on the table gets the pads ([`crate::DetectParams::table_stops_hold`]).

use langshape_geometry::Pose;
use langshape_geometry::gripper::GripperConfig;
use nalgebra::{Point3, Vector3};

use crate::DetectParams;

/// The fingertips of a hand the table stops end this far above the clearance: close enough
/// for the pads to reach a 2 mm blade lying on the table, clear of the table while closing.
const TABLE_STOP_GAP_M: f64 = 0.001;

/// How high a closing-region hand's fingertips are above the table (world z = 0), for
/// [`DetectParams::table_stops_hold`]. Built once per detection: world z is linear in a cloud
/// point and in the hand's depth, so each seed and jaw angle is a few dot products.
#[derive(Clone, Copy)]
pub(crate) struct FingertipHeight {
    /// The cloud frame's up (world +z) in cloud axes.
    up: Vector3<f64>,
    /// The cloud origin's height above the table, m.
    origin_m: f64,
    /// The fingertip's reach along x past the grasp origin (`finger_bite_m`), m.
    bite_m: f64,
    /// The fingers' outer faces either side of the closing line at full opening, m.
    half_span_y_m: f64,
    /// Half the fingers' width (grasp z), m.
    half_width_z_m: f64,
    /// How far above the table every corner must stay (`table_clearance_m`), m.
    clearance_m: f64,
    /// The depth sweep's step (`depth_step_m`), m.
    step_m: f64,
}

/// [`FingertipHeight`] for one seed and jaw angle.
#[derive(Clone, Copy)]
pub(crate) struct TipsAlong {
    /// The lowest fingertip corner's height above the clearance at depth 0, m.
    at_seed_m: f64,
    /// Height change per metre of depth along x (negative: the approach goes down).
    per_depth: f64,
    step_m: f64,
}

impl FingertipHeight {
    pub(crate) fn new(
        world_from_cloud: &Pose,
        gripper: &GripperConfig,
        params: &DetectParams,
    ) -> Self {
        Self {
            up: world_from_cloud.inverse().rotation * Vector3::z(),
            origin_m: world_from_cloud.translation.vector.z,
            bite_m: gripper.finger_bite_m,
            half_span_y_m: 0.5 * gripper.max_opening_m + gripper.finger_thickness_m,
            half_width_z_m: 0.5 * gripper.finger_width_m,
            clearance_m: params.table_clearance_m,
            step_m: params.depth_step_m,
        }
    }

    /// The hand at `seed` with axes `x` (approach), `y` (closing) and `z`.
    pub(crate) fn along(
        &self,
        seed: &Point3<f64>,
        x: &Vector3<f64>,
        y: &Vector3<f64>,
        z: &Vector3<f64>,
    ) -> TipsAlong {
        let per_depth = self.up.dot(x);
        let corner_m =
            -self.half_span_y_m * self.up.dot(y).abs() - self.half_width_z_m * self.up.dot(z).abs();
        TipsAlong {
            at_seed_m: self.origin_m
                + self.up.dot(&seed.coords)
                + self.bite_m * per_depth
                + corner_m
                - self.clearance_m,
            per_depth,
            step_m: self.step_m,
        }
    }
}

impl TipsAlong {
    /// Whether the table stops the hand pushed `depth_m` past the seed: one more depth step
    /// would put its lowest fingertip corner (on the seed's closing line, the jaw fully open:
    /// the lowest it can be) below the clearance.
    pub(crate) fn stops_at(&self, depth_m: f64) -> bool {
        self.at_seed_m + (depth_m + self.step_m) * self.per_depth < 1e-9
    }

    /// The depth in `[shallowest_m, deepest_m]` at which the lowest fingertip corner is
    /// [`TABLE_STOP_GAP_M`] above the clearance; `None` for an approach that does not go
    /// down or a depth outside the sweep.
    pub(crate) fn stop_depth_m(&self, shallowest_m: f64, deepest_m: f64) -> Option<f64> {
        if self.per_depth > -1e-6 {
            return None;
        }
        let d = (TABLE_STOP_GAP_M - self.at_seed_m) / self.per_depth;
        (shallowest_m..=deepest_m).contains(&d).then_some(d)
    }
}

#[cfg(test)]
mod tests {
    use langshape_geometry::Rng;
    use langshape_geometry::gripper::GripperConfig;

    use langshape_geometry::Pose;

    use crate::{CloudScene, DetectParams};

    /// A 2 mm thick, 25 mm wide, 10 cm long blade lying on the table (world z = 0, the cloud
    /// frame): its top face and its two long sides on a 1.5 mm grid, as a sensor above sees it.
    fn blade_on_table() -> Vec<[f32; 3]> {
        let mut pts = Vec::new();
        let (half_x, half_y, top) = (0.05f32, 0.0125f32, 0.002f32);
        let s = 0.0015f32;
        let (nx, ny) = ((2.0 * half_x / s) as i32, (2.0 * half_y / s) as i32);
        for i in 0..=nx {
            let x = -half_x + i as f32 * s;
            for j in 0..=ny {
                pts.push([x, -half_y + j as f32 * s, top]);
            }
            for y in [-half_y, half_y] {
                pts.push([x, y, 0.5 * top]);
            }
        }
        pts
    }

    const EYE: [f64; 3] = [0.25, 0.05, 0.45];

    fn detect_blade(params: &DetectParams) -> crate::Detection {
        let pts = blade_on_table();
        let scene = CloudScene::new(&pts, params, Some(EYE)).unwrap();
        scene
            .detect(
                None,
                &GripperConfig::default(),
                params,
                Some(&Pose::identity()),
                &mut Rng::from_u64(11),
            )
            .unwrap()
    }

    #[test]
    fn a_blade_lying_on_the_table_gets_the_pads_at_its_edges() {
        let params = DetectParams::default();
        let gripper = GripperConfig::default();
        let d = detect_blade(&params);
        assert!(!d.candidates.is_empty(), "{:?}", d.rejected);
        for c in &d.candidates {
            let corners: Vec<f64> = gripper
                .boxes(c.open_width_m)
                .iter()
                .flat_map(|b| b.corners_grasp())
                .map(|p| (c.cloud_from_grasp * p).z)
                .collect();
            let lowest = corners.iter().copied().fold(f64::INFINITY, f64::min);
            // Above the table, and low enough that the pads reach the 2 mm blade's sides.
            assert!(lowest >= 0.0, "a corner at z = {lowest}");
            assert!(
                lowest < 0.002,
                "the fingertips end at z = {lowest}, above the blade"
            );
            // The pads close level, across the blade (square or slanted: the jaw turns in
            // 22.5 degree steps).
            assert!(c.closing_axis().z.abs() < 0.1, "{:?}", c.closing_axis());
        }
        // One within half a jaw step of square across it (25 mm / cos 11.25 degrees), its
        // contacts on the two long sides.
        assert!(
            d.candidates.iter().any(|c| c.width_m < 0.0256
                && c.contact_a_m[1] * c.contact_b_m[1] < 0.0
                && c.contact_a_m[1].abs().min(c.contact_b_m[1].abs()) > 0.012),
            "{:?}",
            d.candidates
        );
        // The hold depth alone (2 cm behind the fingertips) finds nothing on a 2 mm blade.
        let without = detect_blade(&DetectParams {
            table_stops_hold: false,
            ..DetectParams::default()
        });
        assert!(
            without.candidates.is_empty(),
            "{:?}",
            without.candidates.len()
        );
        assert!(without.rejected.sparse_closing_region > 0);
    }
}
