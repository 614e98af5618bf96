//! The observed cloud a detector samples on (normals, the region's eligible points, the
//! gripper boxes against the cloud, the table plane), the sampler dispatch, and the
//! region-constrained antipodal sampler: seed point, closing axis in the friction cone, far
//! contact on the closing line among the cloud's points, jaw width.

use kiddo::SquaredEuclidean;
use langshape_geometry::directions::{in_cone, perpendicular};
use langshape_geometry::frames::{pose_to_row_major, rotation_from_axes};
use langshape_geometry::gripper::{GripperBox, GripperConfig};
use langshape_geometry::{Pose, Rng};
use nalgebra::{Point3, Translation3, Vector3};

use crate::hidden::ViewShadow;
use crate::normals::{Facing, Tree, build_tree, normals_with_tree, p64};
use crate::table_stop::FingertipHeight;
use crate::{DetectError, DetectParams, Sampler};

/// The stage name in every random stream's key.
pub const STAGE: &str = "grasp_detect";

/// One good grasp candidate, in the cloud's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// Grasp frame (x approach, y closing from contact a to contact b, z = x cross y; origin
    /// between the contacts) in the cloud frame. Closing-region candidates: the contacts are
    /// the outermost points between the fingers, `width_m / 2` either side of the origin
    /// along y, not necessarily on one line with it.
    pub cloud_from_grasp: Pose,
    /// Distance between the two contacts (closing region: along the closing axis).
    pub width_m: f64,
    /// Jaw opening during the approach (width plus the clearance on each side).
    pub open_width_m: f64,
    /// Cloud indices of the seed (left finger, -y) and far (right finger, +y) contacts.
    pub contact_a: usize,
    /// Cloud index of contact b (right finger, +y).
    pub contact_b: usize,
    /// Position of contact a in the cloud frame, m.
    pub contact_a_m: [f64; 3],
    /// Position of contact b in the cloud frame, m.
    pub contact_b_m: [f64; 3],
    /// Estimated (PCA) normals at the contacts.
    pub normal_a: [f64; 3],
    /// Estimated normal at contact b.
    pub normal_b: [f64; 3],
    /// Approach angle around the closing axis from the reference approach (from the sensor,
    /// or towards the centroid), radians.
    pub approach_angle_rad: f64,
    /// The sampling trial (1-based) that produced it.
    pub trial: u32,
}

impl Candidate {
    /// Row-major 4x4 of `cloud_from_grasp` (the dataset's on-disk pose form).
    pub fn cloud_from_grasp_row_major(&self) -> [f64; 16] {
        pose_to_row_major(&self.cloud_from_grasp)
    }

    /// The unit closing axis (grasp y) in the cloud frame.
    pub fn closing_axis(&self) -> Vector3<f64> {
        self.cloud_from_grasp.rotation * Vector3::y()
    }
}

/// Counts of rejected trials (and approaches) by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Rejections {
    /// No cloud point on the closing line within the opening.
    pub no_far_contact: u32,
    /// The far contact is outside the grounded region.
    pub far_outside_region: u32,
    /// The contacts are wider apart than the gripper opens.
    pub too_wide: u32,
    /// The contact line leaves the far contact's friction cone.
    pub outside_cone: u32,
    /// Contact pairs (antipodal) or trials (closing region) with no approach left.
    pub no_free_approach: u32,
    /// Closing-region poses with fewer than `min_closing_points` cloud points between the
    /// fingers.
    pub sparse_closing_region: u32,
    /// Closing-region poses whose outermost points between the fingers (the contacts) are
    /// not both in the grounded region.
    pub contact_outside_region: u32,
    /// Approaches (not trials; closing region: poses) with a cloud point inside a gripper
    /// box.
    pub approach_collides: u32,
    /// Approaches with a gripper corner below the table.
    pub approach_below_table: u32,
    /// Approaches whose hand at the grasp pose reaches into the slab the view hides behind
    /// its points (`occluded_depth_m`).
    pub approach_hidden: u32,
}

/// The outcome of one detection.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Good candidates in the order they were found.
    pub candidates: Vec<Candidate>,
    /// Sampling trials run (at most `max_trials`).
    pub trials: u32,
    /// The trial budget ran out before the stop rule was met (`max_candidates` found, for
    /// [`CloudScene::detect`]).
    pub cap_reached: bool,
    /// Cloud points eligible as seeds (within the region radius of the region; every point
    /// when sampling globally).
    pub seed_points: usize,
    /// Why trials and approaches were rejected.
    pub rejected: Rejections,
}

/// An observed cloud prepared for sampling: its k-d tree and normals (built once, shared by
/// every region and every configuration).
pub struct CloudScene<'c> {
    pub(crate) points: &'c [[f32; 3]],
    pub(crate) tree: Tree,
    pub(crate) normals: Vec<Vector3<f64>>,
    pub(crate) centroid: Point3<f64>,
    /// The sensor of every point (one for a single view, none for a full cloud).
    pub(crate) viewpoints: Viewpoints,
    /// A single view's points as its sensor sees them, built on the first check that needs
    /// it (`occluded_depth_m` > 0; none for merged or full clouds).
    pub(crate) shadow: std::sync::OnceLock<Option<ViewShadow>>,
}

pub(crate) enum Viewpoints {
    None,
    One(Point3<f64>),
    PerPoint(Vec<Point3<f64>>),
}

/// What both samplers are given: the seeds and which points may carry a contact.
pub(crate) struct Task<'a> {
    pub eligible: &'a [bool],
    pub seeds: &'a [usize],
    pub gripper: &'a GripperConfig,
    pub params: &'a DetectParams,
    pub world_from_cloud: Option<&'a Pose>,
    /// The fingertips' height above the table, with a table and `table_stops_hold` on.
    pub table_tips: Option<FingertipHeight>,
    /// When sampling stops, besides the trial cap.
    pub until: Until<'a>,
}

/// A sampler's stop rule besides `max_trials`: a candidate count, or (continuing a detection
/// for [`CloudScene::trials_to_first`]) the first candidate a predicate accepts.
#[derive(Clone, Copy)]
pub(crate) enum Until<'a> {
    Candidates(usize),
    First(&'a dyn Fn(&Candidate) -> bool),
}

impl Until<'_> {
    /// Whether sampling stops with `candidates` found so far (the last one just pushed).
    pub(crate) fn reached(&self, candidates: &[Candidate]) -> bool {
        match self {
            Self::Candidates(n) => candidates.len() >= *n,
            Self::First(wanted) => candidates.last().is_some_and(wanted),
        }
    }
}

impl<'c> CloudScene<'c> {
    /// Estimates the normals (PCA over `params.normal_neighbours`). `viewpoint_m`: the
    /// sensor's position in the cloud frame (normals face it and approaches come from it).
    pub fn new(
        points: &'c [[f32; 3]],
        params: &DetectParams,
        viewpoint_m: Option<[f64; 3]>,
    ) -> Result<Self, DetectError> {
        let facing = match viewpoint_m {
            Some(v) => Facing::Viewpoint(v),
            None => Facing::Centroid,
        };
        Self::with_facing(points, params, &facing)
    }

    /// A cloud merged from several views: `viewpoint_of_point_m[i]` is the sensor that saw
    /// point `i` (its normal faces it, approaches from a seed come from it).
    pub fn multi_view(
        points: &'c [[f32; 3]],
        params: &DetectParams,
        viewpoint_of_point_m: &[[f64; 3]],
    ) -> Result<Self, DetectError> {
        if viewpoint_of_point_m.len() != points.len() {
            return Err(DetectError::ViewpointLength {
                viewpoints: viewpoint_of_point_m.len(),
                points: points.len(),
            });
        }
        Self::with_facing(points, params, &Facing::PerPoint(viewpoint_of_point_m))
    }

    fn with_facing(
        points: &'c [[f32; 3]],
        params: &DetectParams,
        facing: &Facing<'_>,
    ) -> Result<Self, DetectError> {
        params.validate()?;
        let k = params.normal_neighbours as usize;
        if points.len() <= k {
            return Err(DetectError::TooFewPoints {
                points: points.len(),
                needed: k + 1,
            });
        }
        if let Some(index) = points.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(DetectError::NonFinite { index });
        }
        let tree = build_tree(points)?;
        let normals = normals_with_tree(points, &tree, k, facing);
        let centroid = Point3::from(
            points
                .iter()
                .fold(Vector3::zeros(), |a, p| a + p64(p).coords)
                / points.len() as f64,
        );
        Ok(Self {
            points,
            tree,
            normals,
            centroid,
            shadow: std::sync::OnceLock::new(),
            viewpoints: match facing {
                Facing::Centroid => Viewpoints::None,
                Facing::Viewpoint(v) => Viewpoints::One(Point3::from(*v)),
                Facing::PerPoint(v) => {
                    Viewpoints::PerPoint(v.iter().map(|v| Point3::from(*v)).collect())
                }
            },
        })
    }

    /// The observed cloud, m, in its own frame.
    pub fn points(&self) -> &[[f32; 3]] {
        self.points
    }

    /// The estimated unit normal of each point, facing its sensor (or away from the centroid).
    pub fn normals(&self) -> &[Vector3<f64>] {
        &self.normals
    }

    /// Which points may carry a contact: those whose nearest region point is within
    /// `radius_m` (all points without a region).
    pub fn eligible(
        &self,
        region: Option<&[bool]>,
        radius_m: f64,
    ) -> Result<Vec<bool>, DetectError> {
        let Some(mask) = region else {
            return Ok(vec![true; self.points.len()]);
        };
        if mask.len() != self.points.len() {
            return Err(DetectError::RegionLength {
                mask: mask.len(),
                points: self.points.len(),
            });
        }
        let region_pts: Vec<[f32; 3]> = self
            .points
            .iter()
            .zip(mask)
            .filter(|(_, m)| **m)
            .map(|(p, _)| *p)
            .collect();
        if region_pts.is_empty() {
            return Ok(vec![false; self.points.len()]);
        }
        let tree: Tree = build_tree(&region_pts)?;
        let r2 = (radius_m * radius_m) as f32;
        Ok(self
            .points
            .iter()
            .map(|p| {
                tree.query(p)
                    .nearest_one::<SquaredEuclidean<f32>>()
                    .execute()
                    .distance
                    <= r2
            })
            .collect())
    }

    /// Whether any cloud point lies strictly inside one of the boxes at `cloud_from_grasp`.
    pub(crate) fn boxes_hit_cloud(&self, cloud_from_grasp: &Pose, boxes: &[GripperBox]) -> bool {
        let grasp_from_cloud = cloud_from_grasp.inverse();
        // Boxes are axis-aligned in the grasp frame, so each is a centre and half extents.
        let b: Vec<(Vector3<f64>, [f64; 3])> = boxes
            .iter()
            .map(|b| (b.grasp_from_box.translation.vector, b.half_extents_m))
            .collect();
        let reach = boxes
            .iter()
            .flat_map(|b| b.corners_grasp())
            .map(|c| c.coords.norm())
            .fold(0.0f64, f64::max);
        let reach2 = reach * reach;
        self.points.iter().any(|p| {
            let q = grasp_from_cloud * p64(p);
            if q.coords.norm_squared() > reach2 {
                return false;
            }
            b.iter().any(|(c, h)| {
                let d = q.coords - c;
                d.x.abs() < h[0] && d.y.abs() < h[1] && d.z.abs() < h[2]
            })
        })
    }

    /// Whether every gripper corner at `cloud_from_grasp` stays `clearance_m` above the
    /// table (world z = 0); true without a table.
    pub(crate) fn above_table(
        world_from_cloud: Option<&Pose>,
        cloud_from_grasp: &Pose,
        boxes: &[GripperBox],
        clearance_m: f64,
    ) -> bool {
        let Some(w) = world_from_cloud else {
            return true;
        };
        let world_from_grasp = w * cloud_from_grasp;
        boxes.iter().all(|bx| {
            bx.corners_grasp()
                .iter()
                .all(|c| (world_from_grasp * c).z >= clearance_m)
        })
    }

    /// The gripper's boxes at jaw opening `open_m`, swept back along the final approach.
    pub(crate) fn approach_boxes(task: &Task<'_>, open_m: f64) -> [GripperBox; 3] {
        task.gripper
            .boxes(open_m)
            .map(|bx| bx.swept_back(task.params.approach_distance_m))
    }

    /// Whether the hand's `boxes` at `cloud_from_grasp` stay above the table and hold no
    /// cloud point, and (with `occluded_depth_m` on a single view) whether the hand opened to
    /// `open_m` at the grasp pose keeps out of the slab the view hides behind its points;
    /// otherwise counts why (the table first: 24 corners, not the cloud).
    pub(crate) fn hand_free(
        &self,
        cloud_from_grasp: &Pose,
        boxes: &[GripperBox],
        open_m: f64,
        task: &Task<'_>,
        rej: &mut Rejections,
    ) -> bool {
        if !Self::above_table(
            task.world_from_cloud,
            cloud_from_grasp,
            boxes,
            task.params.table_clearance_m,
        ) {
            rej.approach_below_table += 1;
            return false;
        }
        if self.boxes_hit_cloud(cloud_from_grasp, boxes) {
            rej.approach_collides += 1;
            return false;
        }
        let depth_m = task.params.occluded_depth_m;
        if let Some(shadow) = (depth_m > 0.0).then(|| self.view_shadow()).flatten() {
            // The final pose only: that is where the trial checks penetration, and the
            // approach comes from the sensor's side, which the view shows free.
            let hand = task.gripper.boxes(open_m);
            if shadow.hides_hand(cloud_from_grasp, &hand, task.params.line_radius_m, depth_m) {
                rej.approach_hidden += 1;
                return false;
            }
        }
        true
    }

    /// The single view's [`ViewShadow`] (none for merged or full clouds).
    fn view_shadow(&self) -> Option<&ViewShadow> {
        self.shadow
            .get_or_init(|| match &self.viewpoints {
                Viewpoints::One(eye) => {
                    ViewShadow::new(self.points, &self.tree, *eye, self.centroid)
                }
                _ => None,
            })
            .as_ref()
    }

    /// The candidate with contacts `[a, b]` (cloud indices, left and right finger).
    pub(crate) fn candidate(
        &self,
        cloud_from_grasp: Pose,
        width_m: f64,
        open_width_m: f64,
        [a, b]: [usize; 2],
        approach_angle_rad: f64,
        trial: u32,
    ) -> Candidate {
        let at = |i: usize| {
            let p = &self.points[i];
            [p[0] as f64, p[1] as f64, p[2] as f64]
        };
        let normal = |i: usize| {
            let n = self.normals[i];
            [n.x, n.y, n.z]
        };
        Candidate {
            cloud_from_grasp,
            width_m,
            open_width_m,
            contact_a: a,
            contact_b: b,
            contact_a_m: at(a),
            contact_b_m: at(b),
            normal_a: normal(a),
            normal_b: normal(b),
            approach_angle_rad,
            trial,
        }
    }

    /// Samples candidates in the region (`None`: the whole cloud) with `params.sampler`.
    /// `world_from_cloud`: the table is the plane world z = 0 and the gripper must stay above
    /// it. Deterministic for the state of `rng`.
    pub fn detect(
        &self,
        region: Option<&[bool]>,
        gripper: &GripperConfig,
        params: &DetectParams,
        world_from_cloud: Option<&Pose>,
        rng: &mut Rng,
    ) -> Result<Detection, DetectError> {
        self.sample(
            region,
            gripper,
            params,
            world_from_cloud,
            rng,
            Until::Candidates(params.max_candidates as usize),
        )
    }

    /// Sampling trials until the first candidate that `wanted` accepts, at most
    /// `params.max_trials`: the cost of finding a usable grasp (the paper's trial cost, read
    /// as the trials "to get a high-quality grasp candidate" for the task at hand). `det` is
    /// [`Self::detect`]'s result for these arguments and `rng` the stream's state before that
    /// call. When `det`'s candidates hold none and its trials did not run out, sampling is
    /// continued past `max_candidates` from `rng`, to the first accepted candidate: the
    /// sampler's draws do not depend on its stop rule, so its first trials repeat `det`'s.
    #[allow(clippy::too_many_arguments)]
    pub fn trials_to_first(
        &self,
        det: &Detection,
        region: Option<&[bool]>,
        gripper: &GripperConfig,
        params: &DetectParams,
        world_from_cloud: Option<&Pose>,
        mut rng: Rng,
        wanted: impl Fn(&Candidate) -> bool,
    ) -> Result<u32, DetectError> {
        let first = |d: &Detection| d.candidates.iter().find(|c| wanted(c)).map(|c| c.trial);
        if let Some(t) = first(det) {
            return Ok(t);
        }
        if det.cap_reached || det.seed_points == 0 {
            return Ok(params.max_trials);
        }
        let more = self.sample(
            region,
            gripper,
            params,
            world_from_cloud,
            &mut rng,
            Until::First(&wanted),
        )?;
        Ok(first(&more).unwrap_or(params.max_trials))
    }

    pub(crate) fn sample(
        &self,
        region: Option<&[bool]>,
        gripper: &GripperConfig,
        params: &DetectParams,
        world_from_cloud: Option<&Pose>,
        rng: &mut Rng,
        until: Until<'_>,
    ) -> Result<Detection, DetectError> {
        params.validate()?;
        gripper.validate()?;
        let eligible = self.eligible(region, params.region_radius_m)?;
        let seeds: Vec<usize> = (0..self.points.len()).filter(|&i| eligible[i]).collect();
        let mut out = Detection {
            candidates: Vec::new(),
            trials: 0,
            cap_reached: false,
            seed_points: seeds.len(),
            rejected: Rejections::default(),
        };
        if seeds.is_empty() {
            return Ok(out);
        }
        let task = Task {
            eligible: &eligible,
            seeds: &seeds,
            gripper,
            params,
            world_from_cloud,
            table_tips: world_from_cloud
                .filter(|_| params.table_stops_hold)
                .map(|w| FingertipHeight::new(w, gripper, params)),
            until,
        };
        match params.sampler {
            Sampler::Antipodal => self.detect_antipodal(&task, rng, &mut out),
            Sampler::ClosingRegion => self.detect_closing_region(&task, rng, &mut out),
        }
        out.cap_reached = !until.reached(&out.candidates);
        Ok(out)
    }

    fn detect_antipodal(&self, task: &Task<'_>, rng: &mut Rng, out: &mut Detection) {
        let Task {
            eligible,
            seeds,
            gripper,
            params,
            ..
        } = *task;
        let max_open = gripper.max_opening_m;
        let cone_cos = 1.0 / (1.0 + params.friction * params.friction).sqrt();
        let lr2 = params.line_radius_m * params.line_radius_m;
        let n_angles = params.approach_angles as usize;
        let until = task.until;
        let rej = &mut out.rejected;
        while out.trials < params.max_trials && !until.reached(&out.candidates) {
            out.trials += 1;
            let ia = seeds[rng.below(seeds.len() as u64) as usize];
            let a = p64(&self.points[ia]);
            let n_a = self.normals[ia];
            // Axis uniformly inside the cone around the inward normal (as grasp_sample does).
            let axis = in_cone(&-n_a, cone_cos, rng);
            // The far jaw closes from the full opening: the first surface it meets is the
            // on-line point farthest along the axis within the opening.
            let mut far: Option<(usize, f64)> = None;
            for (j, q) in self.points.iter().enumerate() {
                if j == ia {
                    continue;
                }
                let d = p64(q) - a;
                let t = d.dot(&axis);
                if t < params.min_width_m || t > max_open {
                    continue;
                }
                if (d - axis * t).norm_squared() > lr2 {
                    continue;
                }
                if far.is_none_or(|(_, bt)| t > bt) {
                    far = Some((j, t));
                }
            }
            let Some((ib, _)) = far else {
                rej.no_far_contact += 1;
                continue;
            };
            if !eligible[ib] {
                rej.far_outside_region += 1;
                continue;
            }
            let b = p64(&self.points[ib]);
            let width = (b - a).norm();
            if width > max_open || width < params.min_width_m {
                rej.too_wide += 1;
                continue;
            }
            let v = (b - a) / width;
            let n_b = self.normals[ib];
            // Unsigned: a PCA normal seen at a grazing angle (where a single view shows both
            // sides of a part) has an unreliable sign.
            if n_b.dot(&v).abs() < cone_cos {
                rej.outside_cone += 1;
                continue;
            }
            let open = (width + 2.0 * params.pregrasp_clearance_m).min(max_open);
            let centre = Point3::from((a.coords + b.coords) * 0.5);
            let towards = match &self.viewpoints {
                Viewpoints::One(eye) => centre - eye,
                Viewpoints::PerPoint(eyes) => centre - eyes[ia],
                Viewpoints::None => self.centroid - centre,
            };
            let mut x0 = towards - v * towards.dot(&v);
            if x0.norm() < 1e-9 {
                x0 = perpendicular(&v);
            }
            let x0 = x0.normalize();
            let z0 = x0.cross(&v);
            let boxes = Self::approach_boxes(task, open);
            let start = rng.below(n_angles as u64) as usize;
            let mut kept = false;
            for k in 0..n_angles {
                let angle =
                    ((start + k) % n_angles) as f64 * std::f64::consts::TAU / n_angles as f64;
                let x = x0 * angle.cos() + z0 * angle.sin();
                let z = x.cross(&v);
                let cloud_from_grasp = Pose::from_parts(
                    Translation3::from(centre.coords),
                    rotation_from_axes(x, v, z),
                );
                if !self.hand_free(&cloud_from_grasp, &boxes, open, task, rej) {
                    continue;
                }
                out.candidates.push(self.candidate(
                    cloud_from_grasp,
                    width,
                    open,
                    [ia, ib],
                    angle,
                    out.trials,
                ));
                kept = true;
                break;
            }
            if !kept {
                rej.no_free_approach += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// These cases test the far-contact (antipodal) sampler on closed clouds.
    fn antipodal_defaults() -> DetectParams {
        DetectParams {
            sampler: Sampler::Antipodal,
            ..DetectParams::default()
        }
    }

    /// A closed 4 cm cube's surface on a 2 mm grid, centred on the origin (no duplicates at
    /// the edges).
    fn cube_cloud() -> Vec<[f32; 3]> {
        let n = 20;
        let h = 0.02f32;
        let s = 2.0 * h / n as f32;
        let mut pts = Vec::new();
        for i in 0..=n {
            for j in 0..=n {
                for k in 0..=n {
                    let on_face = [i, j, k].iter().any(|&c| c == 0 || c == n);
                    if on_face {
                        pts.push([-h + i as f32 * s, -h + j as f32 * s, -h + k as f32 * s]);
                    }
                }
            }
        }
        pts
    }

    fn run(region: Option<&[bool]>, params: &DetectParams, seed: u64) -> Detection {
        let pts = cube_cloud();
        let scene = CloudScene::new(&pts, params, None).unwrap();
        scene
            .detect(
                region,
                &GripperConfig::default(),
                params,
                None,
                &mut Rng::from_u64(seed),
            )
            .unwrap()
    }

    #[test]
    fn contacts_lie_in_the_grounded_half_of_a_box() {
        let pts = cube_cloud();
        let region: Vec<bool> = pts.iter().map(|p| p[0] < 0.0).collect();
        let params = DetectParams {
            max_candidates: 40,
            max_trials: 400,
            ..antipodal_defaults()
        };
        let d = run(Some(&region), &params, 3);
        assert!(d.candidates.len() >= 10, "{:?}", d.rejected);
        assert_eq!(d.seed_points, pts.iter().filter(|p| p[0] < 0.0025).count());
        for c in &d.candidates {
            // Region points have x < 0; the nearest-neighbour radius (5 mm) admits points up
            // to the next grid column at x = 0.002 (no grid point lies in (0.002, 0.005]).
            for (i, p) in [(c.contact_a, c.contact_a_m), (c.contact_b, c.contact_b_m)] {
                assert!(p[0] <= 0.0021, "contact {i} at {p:?} is outside the region");
            }
            assert!(c.width_m <= GripperConfig::default().max_opening_m);
            // The grasp origin is the contacts' midpoint and y runs from a to b.
            let y = c.closing_axis();
            let ab = Vector3::from(c.contact_b_m) - Vector3::from(c.contact_a_m);
            assert!((ab.normalize() - y).norm() < 1e-9);
        }
        // Global sampling on the same cube reaches the other half too.
        let g = run(None, &params, 3);
        assert!(
            g.candidates
                .iter()
                .any(|c| c.contact_a_m[0] > 0.005 && c.contact_b_m[0] > 0.005)
        );
        // Deterministic for the seed.
        assert_eq!(run(Some(&region), &params, 3), d);
    }

    #[test]
    fn sampling_stops_at_20_candidates_or_150_trials() {
        let params = antipodal_defaults();
        let d = run(None, &params, 5);
        assert_eq!(d.candidates.len(), 20);
        assert!(!d.cap_reached);
        assert!(d.trials < 150, "{}", d.trials);
        // The last candidate came from the last trial: sampling stopped at once.
        assert_eq!(d.candidates.last().map(|c| c.trial), Some(d.trials));
        // A region of one corner point: every far contact leaves it, the cap ends sampling.
        let pts = cube_cloud();
        let mut corner = vec![false; pts.len()];
        corner[0] = true;
        let tight = DetectParams {
            region_radius_m: 0.001,
            ..antipodal_defaults()
        };
        let d = run(Some(&corner), &tight, 5);
        assert_eq!(
            (d.trials, d.candidates.len(), d.cap_reached),
            (150, 0, true)
        );
        assert_eq!(d.seed_points, 1);
        // An empty region runs no trial.
        let none = vec![false; pts.len()];
        let d = run(Some(&none), &params, 5);
        assert_eq!((d.trials, d.seed_points, d.candidates.len()), (0, 0, 0));
    }

    #[test]
    fn no_cloud_point_inside_the_gripper_and_the_table_is_respected() {
        let pts = cube_cloud();
        let params = antipodal_defaults();
        let scene = CloudScene::new(&pts, &params, None).unwrap();
        let gripper = GripperConfig::default();
        let d = scene
            .detect(None, &gripper, &params, None, &mut Rng::from_u64(9))
            .unwrap();
        assert!(!d.candidates.is_empty());
        for c in &d.candidates {
            let boxes = gripper.boxes(c.open_width_m);
            assert!(!scene.boxes_hit_cloud(&c.cloud_from_grasp, &boxes));
        }
        // A jaw closed to 1 cm around a 4 cm cube holds cube points inside its fingers.
        let c = &d.candidates[0];
        assert!(scene.boxes_hit_cloud(&c.cloud_from_grasp, &gripper.boxes(0.01)));
        // The cube 1 m under the table: no gripper fits above it.
        let below = Pose::translation(0.0, 0.0, -1.0);
        let t = scene
            .detect(None, &gripper, &params, Some(&below), &mut Rng::from_u64(9))
            .unwrap();
        assert!(t.candidates.is_empty());
        assert!(t.rejected.approach_below_table > 0);
    }

    #[test]
    fn a_cloud_merged_from_two_views_gets_normals_facing_each_sensor() {
        let pts = cube_cloud();
        // Points of the +x half seen from +x, the rest from -x: the x = 0.02 face's normals
        // face +x and the x = -0.02 face's face -x, as with the centroid rule.
        let eyes: Vec<[f64; 3]> = pts
            .iter()
            .map(|p| {
                if p[0] > 0.0 {
                    [1.0, 0.0, 0.0]
                } else {
                    [-1.0, 0.0, 0.0]
                }
            })
            .collect();
        let params = antipodal_defaults();
        let scene = CloudScene::multi_view(&pts, &params, &eyes).unwrap();
        let central = |p: &[f32; 3]| p[1].abs() < 0.015 && p[2].abs() < 0.015;
        for (p, n) in pts.iter().zip(scene.normals()) {
            if central(p) && (p[0].abs() - 0.02).abs() < 1e-6 {
                assert!((n.x - p[0].signum() as f64).abs() < 1e-6, "{p:?} {n:?}");
            }
        }
        let d = scene
            .detect(
                None,
                &GripperConfig::default(),
                &params,
                None,
                &mut Rng::from_u64(2),
            )
            .unwrap();
        assert!(!d.candidates.is_empty());
        assert!(matches!(
            CloudScene::multi_view(&pts, &params, &eyes[1..]),
            Err(DetectError::ViewpointLength { .. })
        ));
    }

    #[test]
    fn bad_inputs_are_named() {
        let params = antipodal_defaults();
        let few = [[0.0f32; 3]; 5];
        assert!(matches!(
            CloudScene::new(&few, &params, None),
            Err(DetectError::TooFewPoints { .. })
        ));
        let pts = cube_cloud();
        let scene = CloudScene::new(&pts, &params, None).unwrap();
        let short = vec![true; 3];
        let e = scene
            .detect(
                Some(&short),
                &GripperConfig::default(),
                &params,
                None,
                &mut Rng::from_u64(1),
            )
            .unwrap_err();
        assert!(e.to_string().contains("region mask has 3 entries"), "{e}");
    }
}
