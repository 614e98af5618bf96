//! Renderer parameters (the `[render]` section of a manifest) and their validation.

use langshape_schema::Intrinsics;
use serde::{Deserialize, Serialize};

use crate::error::RenderError;

/// Upper bound on any per-observation point count, so a typo in a manifest cannot ask for a
/// multi-gigabyte allocation per object.
pub const MAX_POINTS_PER_OBSERVATION: u32 = 1 << 22;

/// Everything that shapes the rendered clouds. `Default` gives the paper's setup: 3 table
/// placements x 4 viewpoints of 4,096 points plus one 10,000-point full cloud, seen by a
/// RealSense-like 640x480 camera from 0.45-0.75 m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RenderParams {
    /// Pinhole camera of every partial view (OpenCV convention, pixels).
    pub intrinsics: Intrinsics,
    /// Random stable table placements per object.
    pub placements: u16,
    /// Cameras on the ring around each placement.
    pub views_per_placement: u16,
    /// Points kept per partial view (subsampled, or padded with replacement).
    pub points_per_view: u32,
    /// Points sampled on the whole surface for the full (omni) observation.
    pub full_points: u32,
    /// Camera elevation above the table plane, `[min, max]` radians, drawn uniformly.
    pub camera_elevation_rad: [f64; 2],
    /// Camera distance from the object's world bounding-box centre, `[min, max]` metres.
    pub camera_distance_m: [f64; 2],
    /// The camera is never closer than this many bounding-sphere radii (half the world bbox
    /// diagonal) to the target, so a large object never swallows the camera; 0 disables it.
    pub camera_min_distance_radii: f64,
    /// Uniform jitter `[-j, j]` added to each evenly spaced ring azimuth, radians.
    pub azimuth_jitter_rad: f64,
    /// The object's xy centre is drawn uniformly in `[-h, h]^2` on the table, metres.
    pub table_xy_half_extent_m: f64,
    /// Depth range limit of the sensor, metres; farther surfaces are not seen.
    pub max_depth_m: f64,
    /// A view with fewer ray hits than this re-draws its camera (same ring slot, fresh
    /// elevation, distance and jitter) up to `camera_retries` times and keeps the attempt with
    /// the most hits. Whatever it ends with is still written: below `points_per_view` hits it
    /// is padded by sampling with replacement and `hit_count` records the true number; only a
    /// view with zero hits is an error ([`RenderError::EmptyView`]).
    pub min_view_hits: u32,
    /// See `min_view_hits`.
    pub camera_retries: u32,
}

impl Default for RenderParams {
    fn default() -> Self {
        Self {
            intrinsics: Intrinsics::default(),
            placements: 3,
            views_per_placement: 4,
            points_per_view: 4096,
            full_points: 10_000,
            camera_elevation_rad: [0.35, 1.1],
            camera_distance_m: [0.45, 0.75],
            camera_min_distance_radii: 1.5,
            azimuth_jitter_rad: 0.25,
            table_xy_half_extent_m: 0.1,
            max_depth_m: 10.0,
            min_view_hits: 512,
            camera_retries: 2,
        }
    }
}

fn bad(field: &'static str, reason: String) -> RenderError {
    RenderError::InvalidParam { field, reason }
}

fn check_range(
    field: &'static str,
    r: [f64; 2],
    lo_bound: f64,
    hi_bound: f64,
) -> Result<(), RenderError> {
    let [lo, hi] = r;
    if !(lo.is_finite() && hi.is_finite() && lo <= hi && lo > lo_bound && hi < hi_bound) {
        return Err(bad(
            field,
            format!(
                "must be [min, max] with {lo_bound} < min <= max < {hi_bound}, got [{lo}, {hi}]"
            ),
        ));
    }
    Ok(())
}

impl RenderParams {
    /// Number of observations per object: the full cloud plus every partial view.
    pub fn observations(&self) -> usize {
        1 + self.placements as usize * self.views_per_placement as usize
    }

    /// Checks ranges and consistency; the error names the offending field.
    pub fn validate(&self) -> Result<(), RenderError> {
        let k = &self.intrinsics;
        if k.width == 0 || k.height == 0 || k.width > 16_384 || k.height > 16_384 {
            return Err(bad(
                "intrinsics",
                format!(
                    "width and height must be in 1..=16384, got {}x{}",
                    k.width, k.height
                ),
            ));
        }
        if !(k.fx.is_finite() && k.fy.is_finite() && k.fx > 0.0 && k.fy > 0.0) {
            return Err(bad(
                "intrinsics",
                format!("fx and fy must be positive, got {} and {}", k.fx, k.fy),
            ));
        }
        if !(k.cx.is_finite() && k.cy.is_finite()) {
            return Err(bad("intrinsics", "cx and cy must be finite".into()));
        }
        if self.placements == 0 {
            return Err(bad("placements", "must be at least 1".into()));
        }
        if self.views_per_placement == 0 {
            return Err(bad("views_per_placement", "must be at least 1".into()));
        }
        // Observation indices are u16 in the `clouds` table.
        if self.observations() > u16::MAX as usize {
            return Err(bad(
                "placements",
                format!(
                    "1 + placements * views_per_placement must fit in u16, got {}",
                    self.observations()
                ),
            ));
        }
        for (field, n) in [
            ("points_per_view", self.points_per_view),
            ("full_points", self.full_points),
        ] {
            if n == 0 || n > MAX_POINTS_PER_OBSERVATION {
                return Err(bad(
                    field,
                    format!("must be in 1..={MAX_POINTS_PER_OBSERVATION}, got {n}"),
                ));
            }
        }
        // Elevation strictly between the table plane and the zenith: at 0 the camera would
        // sit on the table, at pi/2 "world z up" no longer fixes the image roll.
        check_range(
            "camera_elevation_rad",
            self.camera_elevation_rad,
            0.0,
            std::f64::consts::FRAC_PI_2 - 1e-3,
        )?;
        check_range("camera_distance_m", self.camera_distance_m, 0.0, 1e3)?;
        if !(self.camera_min_distance_radii.is_finite() && self.camera_min_distance_radii >= 0.0) {
            return Err(bad(
                "camera_min_distance_radii",
                format!("must be >= 0, got {}", self.camera_min_distance_radii),
            ));
        }
        if !(self.azimuth_jitter_rad.is_finite()
            && (0.0..=std::f64::consts::PI).contains(&self.azimuth_jitter_rad))
        {
            return Err(bad(
                "azimuth_jitter_rad",
                format!("must be in [0, pi], got {}", self.azimuth_jitter_rad),
            ));
        }
        if !(self.table_xy_half_extent_m.is_finite() && self.table_xy_half_extent_m >= 0.0) {
            return Err(bad(
                "table_xy_half_extent_m",
                format!("must be >= 0, got {}", self.table_xy_half_extent_m),
            ));
        }
        if !(self.max_depth_m.is_finite() && self.max_depth_m > self.camera_distance_m[0]) {
            return Err(bad(
                "max_depth_m",
                format!(
                    "must exceed the minimum camera distance {}, got {}",
                    self.camera_distance_m[0], self.max_depth_m
                ),
            ));
        }
        if self.camera_retries > 16 {
            return Err(bad(
                "camera_retries",
                format!("must be at most 16, got {}", self.camera_retries),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_paper_setup_and_valid() {
        let p = RenderParams::default();
        p.validate().unwrap();
        assert_eq!(p.observations(), 13);
        assert_eq!((p.points_per_view, p.full_points), (4096, 10_000));
    }

    #[test]
    fn bad_fields_are_named() {
        let cases: Vec<(&str, RenderParams)> = vec![
            (
                "placements",
                RenderParams {
                    placements: 0,
                    ..Default::default()
                },
            ),
            (
                "views_per_placement",
                RenderParams {
                    views_per_placement: 0,
                    ..Default::default()
                },
            ),
            (
                "points_per_view",
                RenderParams {
                    points_per_view: 0,
                    ..Default::default()
                },
            ),
            (
                "full_points",
                RenderParams {
                    full_points: MAX_POINTS_PER_OBSERVATION + 1,
                    ..Default::default()
                },
            ),
            (
                "camera_elevation_rad",
                RenderParams {
                    camera_elevation_rad: [1.0, 0.5],
                    ..Default::default()
                },
            ),
            (
                "camera_elevation_rad",
                RenderParams {
                    camera_elevation_rad: [0.0, 0.5],
                    ..Default::default()
                },
            ),
            (
                "camera_distance_m",
                RenderParams {
                    camera_distance_m: [0.5, f64::NAN],
                    ..Default::default()
                },
            ),
            (
                "azimuth_jitter_rad",
                RenderParams {
                    azimuth_jitter_rad: -0.1,
                    ..Default::default()
                },
            ),
            (
                "max_depth_m",
                RenderParams {
                    max_depth_m: 0.1,
                    ..Default::default()
                },
            ),
            (
                "placements",
                RenderParams {
                    placements: 300,
                    views_per_placement: 300,
                    ..Default::default()
                },
            ),
            (
                "intrinsics",
                RenderParams {
                    intrinsics: Intrinsics {
                        fx: 0.0,
                        ..Default::default()
                    },
                    ..Default::default()
                },
            ),
        ];
        for (field, p) in cases {
            let e = p.validate().unwrap_err();
            match &e {
                RenderError::InvalidParam { field: f, .. } => assert_eq!(*f, field, "{e}"),
                other => panic!("unexpected {other}"),
            }
            assert!(e.to_string().contains(field), "{e}");
        }
    }

    #[test]
    fn serde_defaults_and_unknown_fields() {
        let p: RenderParams = serde_json::from_str(r#"{"placements": 2}"#).unwrap();
        assert_eq!(p.placements, 2);
        assert_eq!(p.views_per_placement, 4);
        let e = serde_json::from_str::<RenderParams>(r#"{"points_per_veiw": 3}"#).unwrap_err();
        assert!(e.to_string().contains("points_per_veiw"), "{e}");
        let back: RenderParams =
            serde_json::from_str(&serde_json::to_string(&RenderParams::default()).unwrap())
                .unwrap();
        assert_eq!(back, RenderParams::default());
    }
}
