//! The closing-region sampler (GPD / PointNetGPD style): a grasp is a hand pose whose closing
//! region holds cloud points and whose boxes hold none, so one observed side of a part is
//! enough; the contacts are the outermost points between the fingers.

use langshape_geometry::frames::rotation_from_axes;
use langshape_geometry::gripper::GripperConfig;
use langshape_geometry::{Pose, Rng};
use nalgebra::{Point3, Translation3, Vector3};

use langshape_geometry::directions::{in_cone, perpendicular};

use crate::detect::Task;
use crate::normals::p64;
use crate::{CloudScene, DetectParams, Detection, Rejections};

/// The points of one candidate hand orientation, in seed-centred grasp axes: (index, x, y,
/// z) with x along the approach, y the closing axis.
struct Local {
    idx: u32,
    g: [f64; 3],
}

/// A hand pose of one trial whose closing region fits, `depth_m` past the seed.
struct HandPose {
    depth_m: f64,
    k: u32,
    angle: f64,
    y: nalgebra::Vector3<f64>,
    z: nalgebra::Vector3<f64>,
    crop: Crop,
}

/// What a closing region holds: the outermost points along y and how many points lie
/// `min_hold_depth_m` or more behind the bite line (where the pads hold; near the
/// fingertips they only graze).
struct Crop {
    held: u32,
    min_y: f64,
    max_y: f64,
    at_min: u32,
    at_max: u32,
}

/// The box between the fingers at full opening, in grasp axes, and the hold line.
struct ClosingBox {
    x_lo: f64,
    x_hi: f64,
    half_y: f64,
    half_z: f64,
    hold_x: f64,
}

/// `hold_x`: points at or behind it (grasp x) count as held.
fn crop(local: &[Local], depth_m: f64, b: &ClosingBox, hold_x: f64) -> Crop {
    let mut c = Crop {
        held: 0,
        min_y: f64::INFINITY,
        max_y: f64::NEG_INFINITY,
        at_min: 0,
        at_max: 0,
    };
    for p in local {
        // Pushing the hand `depth_m` along x moves every point back by as much in grasp x.
        let x = p.g[0] - depth_m;
        if x < b.x_lo || x > b.x_hi || p.g[1].abs() > b.half_y || p.g[2].abs() > b.half_z {
            continue;
        }
        if x <= hold_x {
            c.held += 1;
        }
        if p.g[1] < c.min_y {
            c.min_y = p.g[1];
            c.at_min = p.idx;
        }
        if p.g[1] > c.max_y {
            c.max_y = p.g[1];
            c.at_max = p.idx;
        }
    }
    c
}

/// How a hand is pushed in at a seed: the closing box, the depth steps from the deepest pose
/// out to the fingertips, and how far from the seed a point can matter.
struct DepthSweep {
    closing_box: ClosingBox,
    /// How far the hand is pushed past the seed at step 0 (the seed at the fingers' base), m.
    deepest_m: f64,
    /// Steps after the deepest one (the last puts the seed near the fingertips).
    steps: u32,
    depth_step_m: f64,
    /// Squared distance from the seed beyond which a point cannot enter the closing region at
    /// any depth, m^2.
    reach2_m2: f64,
}

impl DepthSweep {
    fn new(gripper: &GripperConfig, params: &DetectParams) -> Self {
        // The closing region in grasp axes: the fingers' extent along x and z, the full
        // opening along y.
        let half_y = 0.5 * gripper.max_opening_m;
        let half_z = 0.5 * gripper.finger_width_m;
        let closing_box = ClosingBox {
            x_lo: gripper.finger_bite_m - gripper.finger_length_m,
            x_hi: gripper.finger_bite_m,
            half_y,
            half_z,
            hold_x: -params.min_hold_depth_m,
        };
        // Deepest: the seed at the fingers' base; shallowest: at the fingertips.
        let deepest = gripper.finger_length_m - gripper.finger_bite_m;
        let steps = (gripper.finger_length_m / params.depth_step_m).floor() as u32;
        let reach = deepest + gripper.finger_length_m + (half_y * half_y + half_z * half_z).sqrt();
        Self {
            closing_box,
            deepest_m: deepest,
            steps,
            depth_step_m: params.depth_step_m,
            reach2_m2: reach * reach,
        }
    }

    /// How far the hand is pushed past the seed at step `s` (0: the deepest), m.
    fn depth_m(&self, s: u32) -> f64 {
        self.deepest_m - s as f64 * self.depth_step_m
    }
}

/// One trial's seed point and approach, in the cloud frame.
struct Seed {
    a: Point3<f64>,
    /// Unit approach direction (grasp x).
    x: Vector3<f64>,
}

/// Buffers reused by every trial, so the trial loop does not allocate.
#[derive(Default)]
struct TrialBuffers {
    /// Cloud indices within reach of the seed.
    near: Vec<u32>,
    /// Those points in the axes of the jaw angle at hand.
    local: Vec<Local>,
    /// The trial's fitting hand poses.
    poses: Vec<HandPose>,
    /// Which jaw angles already gave a candidate.
    angle_used: Vec<bool>,
}

/// Whether a closing region `c` makes a grasp: enough points held, a width the jaw fits
/// around with its clearance, both contacts in the region; otherwise counts why not.
fn closing_fits(
    c: &Crop,
    eligible: &[bool],
    params: &DetectParams,
    max_open_m: f64,
    rej: &mut Rejections,
) -> bool {
    if c.held < params.min_closing_points {
        rej.sparse_closing_region += 1;
        return false;
    }
    let width = c.max_y - c.min_y;
    if width + 2.0 * params.pregrasp_clearance_m > max_open_m {
        rej.too_wide += 1;
        return false;
    }
    if width < params.min_width_m {
        rej.sparse_closing_region += 1;
        return false;
    }
    if !(eligible[c.at_min as usize] && eligible[c.at_max as usize]) {
        rej.contact_outside_region += 1;
        return false;
    }
    true
}

/// Deepest first, then most points held, then the angle order: a total order, so the pick
/// does not depend on the sort's stability.
fn sort_deepest_first(poses: &mut [HandPose]) {
    poses.sort_by(|p, q| {
        q.depth_m
            .total_cmp(&p.depth_m)
            .then(q.crop.held.cmp(&p.crop.held))
            .then(p.k.cmp(&q.k))
    });
}

impl CloudScene<'_> {
    /// Closing-region sampling; see [`crate::Sampler::ClosingRegion`]. Each trial draws a seed
    /// in the region and an approach within `approach_tilt_rad` of its inward normal, then
    /// turns the jaw axis about the approach through `approach_angles` evenly spaced angles
    /// (from a random start; half a turn, as the jaw is symmetric) and, for each, pushes the
    /// hand from its deepest position out in `depth_step_m` steps. Of the poses that hold at
    /// least `min_closing_points` points between the pads, fit the jaw around them (with the
    /// pre-grasp clearance) and have both contacts in the region, the deepest (then the one
    /// holding most points) with no cloud point in its swept boxes and every corner above
    /// the table is a candidate, and so is the deepest free pose of each further jaw angle up
    /// to `hands_per_trial` (GPD keeps every free hand of a sampled point).
    pub(crate) fn detect_closing_region(
        &self,
        task: &Task<'_>,
        rng: &mut Rng,
        out: &mut Detection,
    ) {
        let Task { seeds, params, .. } = *task;
        let sweep = DepthSweep::new(task.gripper, params);
        let n_angles = params.approach_angles as usize;
        let until = task.until;
        let tilt_cos = params.approach_tilt_rad.cos();
        let mut buf = TrialBuffers::default();
        while out.trials < params.max_trials && !until.reached(&out.candidates) {
            out.trials += 1;
            let ia = seeds[rng.below(seeds.len() as u64) as usize];
            let seed = Seed {
                a: p64(&self.points[ia]),
                x: in_cone(&-self.normals[ia], tilt_cos, rng).normalize(),
            };
            self.collect_near(&seed.a, sweep.reach2_m2, &mut buf.near);
            let start = rng.below(n_angles as u64) as usize;
            // Every (jaw angle, depth) whose closing region fits, then the deepest (most
            // points held on a tie) that is free of the cloud and the table: the hand
            // pushed in as far as it goes, GPD's rule, over all jaw angles.
            self.fitting_poses(task, &sweep, &seed, start, &mut buf, &mut out.rejected);
            sort_deepest_first(&mut buf.poses);
            if self.keep_free_hands(task, &seed, &mut buf, out) == 0 {
                out.rejected.no_free_approach += 1;
            }
        }
    }

    /// The cloud points within reach of `a` (squared distance `reach2_m2`), into `near`
    /// (cleared first), in index order.
    fn collect_near(&self, a: &Point3<f64>, reach2_m2: f64, near: &mut Vec<u32>) {
        near.clear();
        near.extend(
            self.points
                .iter()
                .enumerate()
                .filter(|(_, q)| (p64(q) - *a).norm_squared() <= reach2_m2)
                .map(|(j, _)| j as u32),
        );
    }

    /// Every (jaw angle, depth) of a trial whose closing region fits, into `buf.poses`
    /// (cleared first), counting why the others do not; the jaw angles run over half a turn
    /// from the `start`-th.
    fn fitting_poses(
        &self,
        task: &Task<'_>,
        sweep: &DepthSweep,
        seed: &Seed,
        start: usize,
        buf: &mut TrialBuffers,
        rej: &mut Rejections,
    ) {
        let Task {
            eligible, params, ..
        } = *task;
        let max_open = task.gripper.max_opening_m;
        let n_angles = params.approach_angles as usize;
        let TrialBuffers {
            near, local, poses, ..
        } = buf;
        let (a, x) = (seed.a, seed.x);
        let y0 = perpendicular(&x);
        let z0 = x.cross(&y0);
        poses.clear();
        for k in 0..n_angles {
            let angle = ((start + k) % n_angles) as f64 * std::f64::consts::PI / n_angles as f64;
            let y = y0 * angle.cos() + z0 * angle.sin();
            let z = x.cross(&y);
            local.clear();
            local.extend(near.iter().map(|&j| {
                let d = p64(&self.points[j as usize]) - a;
                Local {
                    idx: j,
                    g: [d.dot(&x), d.dot(&y), d.dot(&z)],
                }
            }));
            let tips = task.table_tips.map(|t| t.along(&a, &x, &y, &z));
            // The depth steps, then (for a hand the table stops) the depth that brings the
            // fingertips down to the table: a part thinner than a step still gets the pads.
            let stop =
                tips.and_then(|t| t.stop_depth_m(sweep.depth_m(sweep.steps), sweep.deepest_m));
            for depth in (0..=sweep.steps).map(|s| sweep.depth_m(s)).chain(stop) {
                let hold_x = if tips.is_some_and(|t| t.stops_at(depth)) {
                    sweep.closing_box.x_hi
                } else {
                    sweep.closing_box.hold_x
                };
                let c = crop(local, depth, &sweep.closing_box, hold_x);
                if !closing_fits(&c, eligible, params, max_open, rej) {
                    continue;
                }
                poses.push(HandPose {
                    depth_m: depth,
                    k: k as u32,
                    angle,
                    y,
                    z,
                    crop: c,
                });
            }
        }
    }

    /// The candidates of a trial's sorted `buf.poses`: the deepest pose of each jaw angle
    /// whose hand is free of the cloud and the table, up to `hands_per_trial` (or the stop
    /// rule); returns how many it kept.
    fn keep_free_hands(
        &self,
        task: &Task<'_>,
        seed: &Seed,
        buf: &mut TrialBuffers,
        out: &mut Detection,
    ) -> u32 {
        let params = task.params;
        let max_open = task.gripper.max_opening_m;
        let TrialBuffers {
            poses, angle_used, ..
        } = buf;
        let (a, x) = (seed.a, seed.x);
        angle_used.clear();
        angle_used.resize(params.approach_angles as usize, false);
        let mut kept = 0u32;
        for p in poses.iter() {
            if kept >= params.hands_per_trial || task.until.reached(&out.candidates) {
                break;
            }
            if angle_used[p.k as usize] {
                continue;
            }
            let c = &p.crop;
            let width = c.max_y - c.min_y;
            let depth = p.depth_m;
            let centre = a + x * depth + p.y * (0.5 * (c.min_y + c.max_y));
            let cloud_from_grasp = Pose::from_parts(
                Translation3::from(centre.coords),
                rotation_from_axes(x, p.y, p.z),
            );
            let open = if params.full_opening {
                max_open
            } else {
                (width + 2.0 * params.pregrasp_clearance_m).min(max_open)
            };
            let boxes = Self::approach_boxes(task, open);
            if !self.hand_free(&cloud_from_grasp, &boxes, open, task, &mut out.rejected) {
                continue;
            }
            out.candidates.push(self.candidate(
                cloud_from_grasp,
                width,
                open,
                [c.at_min as usize, c.at_max as usize],
                p.angle,
                out.trials,
            ));
            angle_used[p.k as usize] = true;
            kept += 1;
        }
        kept
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::Until;
    use crate::{Candidate, DetectParams, Sampler};
    use langshape_geometry::gripper::GripperConfig;
    use nalgebra::Vector3;

    /// The faces of a 4 cm cube (centred on the origin, 2 mm grid) that a camera at
    /// `EYE` sees: +x and +z; the far sides are not observed, as in a partial view.
    const EYE: [f64; 3] = [0.4, 0.1, 0.3];

    fn single_view_cube() -> Vec<[f32; 3]> {
        let n = 20;
        let h = 0.02f32;
        let s = 2.0 * h / n as f32;
        let mut pts = Vec::new();
        for i in 0..=n {
            for j in 0..=n {
                for k in 0..=n {
                    if i == n || k == n {
                        pts.push([-h + i as f32 * s, -h + j as f32 * s, -h + k as f32 * s]);
                    }
                }
            }
        }
        pts
    }

    fn detect(sampler: Sampler, region: Option<&[bool]>, seed: u64) -> Detection {
        let params = DetectParams {
            sampler,
            ..DetectParams::default()
        };
        detect_with(&params, region, seed)
    }

    fn detect_with(params: &DetectParams, region: Option<&[bool]>, seed: u64) -> Detection {
        let pts = single_view_cube();
        let scene = CloudScene::new(&pts, params, Some(EYE)).unwrap();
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
    fn a_single_view_yields_grasps_where_the_antipodal_sampler_finds_no_far_contact() {
        let closing = detect(Sampler::ClosingRegion, None, 4);
        assert_eq!(closing.candidates.len(), 20, "{:?}", closing.rejected);
        assert!(closing.trials < 60, "{} trials", closing.trials);
        let antipodal = detect(Sampler::Antipodal, None, 4);
        assert!(
            antipodal.candidates.len() < closing.candidates.len() / 2,
            "antipodal {} vs closing {}",
            antipodal.candidates.len(),
            closing.candidates.len()
        );
        let pts = single_view_cube();
        let params = DetectParams::default();
        let scene = CloudScene::new(&pts, &params, Some(EYE)).unwrap();
        let gripper = GripperConfig::default();
        for c in &closing.candidates {
            // The jaw fits around the points with the clearance on both sides.
            assert!(c.width_m + 2.0 * params.pregrasp_clearance_m <= gripper.max_opening_m);
            assert!(c.width_m >= params.min_width_m, "{}", c.width_m);
            assert!(c.open_width_m <= gripper.max_opening_m);
            assert!(!scene.boxes_hit_cloud(&c.cloud_from_grasp, &gripper.boxes(c.open_width_m)));
            // The contacts are the outermost points along the closing axis, at the jaw's
            // half width either side of the grasp origin.
            let y = c.closing_axis();
            let o = c.cloud_from_grasp.translation.vector;
            let ya = (Vector3::from(c.contact_a_m) - o).dot(&y);
            let yb = (Vector3::from(c.contact_b_m) - o).dot(&y);
            assert!((ya + 0.5 * c.width_m).abs() < 1e-9 && (yb - 0.5 * c.width_m).abs() < 1e-9);
        }
        assert_eq!(detect(Sampler::ClosingRegion, None, 4), closing);
    }

    #[test]
    fn trials_to_first_continues_past_the_candidate_stop_where_the_first_trials_repeat() {
        let pts = single_view_cube();
        let gripper = GripperConfig::default();
        for sampler in [Sampler::ClosingRegion, Sampler::Antipodal] {
            let params = DetectParams {
                sampler,
                ..DetectParams::default()
            };
            let scene = CloudScene::new(&pts, &params, Some(EYE)).unwrap();
            let rng = Rng::from_u64(4);
            let det = scene
                .detect(None, &gripper, &params, None, &mut rng.clone())
                .unwrap();
            let sample_until = |until: Until<'_>| {
                scene
                    .sample(None, &gripper, &params, None, &mut rng.clone(), until)
                    .unwrap()
            };
            let all = sample_until(Until::Candidates(usize::MAX));
            let n = det.candidates.len();
            assert_eq!(all.candidates[..n], det.candidates[..], "{sampler:?}");
            let cost = |wanted: &dyn Fn(&Candidate) -> bool| {
                scene
                    .trials_to_first(&det, None, &gripper, &params, None, rng.clone(), wanted)
                    .unwrap()
            };
            assert_eq!(cost(&|_| false), params.max_trials, "{sampler:?}");
            if let Some(c) = det.candidates.last() {
                assert_eq!(cost(&|d| d == c), c.trial, "{sampler:?}");
            }
            if sampler == Sampler::ClosingRegion {
                // The cube's faces give far more than 20 candidates in 150 trials.
                assert!(!det.cap_reached && all.candidates.len() > n + 10);
                let later = &all.candidates[n + 10];
                assert!(later.trial > det.trials);
                assert_eq!(cost(&|d| d == later), later.trial);
                // The continued run stops at that candidate: its trials end there.
                let wanted = |d: &Candidate| d == later;
                let stopped = sample_until(Until::First(&wanted));
                assert_eq!(stopped.trials, later.trial);
                assert_eq!(stopped.candidates.last(), Some(later));
                assert!(!stopped.cap_reached);
            }
        }
    }

    #[test]
    fn full_opening_checks_and_opens_the_whole_jaw() {
        let pts = single_view_cube();
        let params = DetectParams {
            full_opening: true,
            ..DetectParams::default()
        };
        let gripper = GripperConfig::default();
        let scene = CloudScene::new(&pts, &params, Some(EYE)).unwrap();
        let d = scene
            .detect(None, &gripper, &params, None, &mut Rng::from_u64(4))
            .unwrap();
        assert!(!d.candidates.is_empty(), "{:?}", d.rejected);
        for c in &d.candidates {
            assert_eq!(c.open_width_m, gripper.max_opening_m);
            assert!(c.width_m < c.open_width_m);
            assert!(!scene.boxes_hit_cloud(&c.cloud_from_grasp, &gripper.boxes(c.open_width_m)));
        }
        // the narrower default opening is what the flag changes
        let narrow = detect(Sampler::ClosingRegion, None, 4);
        assert!(
            narrow
                .candidates
                .iter()
                .all(|c| c.open_width_m < gripper.max_opening_m)
        );
    }

    #[test]
    fn hands_per_trial_keeps_one_free_hand_per_jaw_angle_and_fewer_trials() {
        let pts = single_view_cube();
        let gripper = GripperConfig::default();
        let run = |hands: u32| {
            let params = DetectParams {
                hands_per_trial: hands,
                ..DetectParams::default()
            };
            let scene = CloudScene::new(&pts, &params, Some(EYE)).unwrap();
            let d = scene
                .detect(None, &gripper, &params, None, &mut Rng::from_u64(4))
                .unwrap();
            (scene, d)
        };
        let (_, one) = run(1);
        let (scene, many) = run(8);
        assert_eq!(
            many,
            detect(Sampler::ClosingRegion, None, 4),
            "8 is the default"
        );
        // more than the jaw angles is every angle
        assert_eq!(run(50).1, many);
        assert_eq!(many.candidates.len(), 20, "{:?}", many.rejected);
        assert!(
            many.trials < one.trials,
            "{} trials with 8 hands per trial, {} with 1",
            many.trials,
            one.trials
        );
        let mut per_trial: std::collections::BTreeMap<u32, Vec<f64>> = Default::default();
        for c in &many.candidates {
            assert!(!scene.boxes_hit_cloud(&c.cloud_from_grasp, &gripper.boxes(c.open_width_m)));
            per_trial
                .entry(c.trial)
                .or_default()
                .push(c.approach_angle_rad);
        }
        assert!(per_trial.values().any(|a| a.len() > 1), "{per_trial:?}");
        for angles in per_trial.values() {
            assert!(angles.len() <= 8);
            let mut sorted = angles.clone();
            sorted.sort_by(f64::total_cmp);
            sorted.dedup();
            assert_eq!(
                sorted.len(),
                angles.len(),
                "two hands at one jaw angle: {angles:?}"
            );
        }
        let e = DetectParams {
            hands_per_trial: 0,
            ..DetectParams::default()
        }
        .validate()
        .unwrap_err();
        assert!(e.to_string().contains("hands_per_trial"), "{e}");
    }

    /// Whether a hand opened to `open_m` at `cloud_from_grasp` reaches into the true 4 cm
    /// cube (by samples 1 mm apart inside the boxes, 1 mm of contact allowed).
    fn hand_enters_cube(cloud_from_grasp: &Pose, open_m: f64) -> bool {
        let h = 0.019;
        GripperConfig::default().boxes(open_m).iter().any(|b| {
            let e = b.half_extents_m;
            let n = e.map(|v| (2000.0 * v).ceil() as i32);
            (0..=n[0]).any(|i| {
                (0..=n[1]).any(|j| {
                    (0..=n[2]).any(|k| {
                        let local = nalgebra::Point3::new(
                            -e[0] + 0.001 * i as f64,
                            -e[1] + 0.001 * j as f64,
                            -e[2] + 0.001 * k as f64,
                        );
                        let q = cloud_from_grasp * b.grasp_from_box * local;
                        q.x.abs() < h && q.y.abs() < h && q.z.abs() < h
                    })
                })
            })
        })
    }

    #[test]
    fn occluded_depth_keeps_the_hand_out_of_the_cube_side_the_view_does_not_show() {
        let run = |occluded_depth_m: f64| {
            let params = DetectParams {
                occluded_depth_m,
                ..DetectParams::default()
            };
            detect_with(&params, None, 4)
        };
        let entering = |d: &Detection| {
            d.candidates
                .iter()
                .filter(|c| hand_enters_cube(&c.cloud_from_grasp, c.open_width_m))
                .count()
        };
        let off = run(0.0);
        assert_eq!(off.rejected.approach_hidden, 0);
        assert!(
            entering(&off) > 0,
            "the cloud check alone lets hands into the cube"
        );
        let on = run(0.02);
        assert!(on.rejected.approach_hidden > 0, "{:?}", on.rejected);
        assert!(!on.candidates.is_empty(), "{:?}", on.rejected);
        assert_eq!(
            entering(&on),
            0,
            "{} of {}",
            entering(&on),
            on.candidates.len()
        );
    }

    #[test]
    fn closing_region_contacts_lie_in_the_grounded_region() {
        let pts = single_view_cube();
        let region: Vec<bool> = pts.iter().map(|p| p[1] < 0.0).collect();
        let d = detect(Sampler::ClosingRegion, Some(&region), 8);
        assert!(!d.candidates.is_empty(), "{:?}", d.rejected);
        assert!(d.rejected.contact_outside_region > 0);
        for c in &d.candidates {
            for p in [c.contact_a_m, c.contact_b_m] {
                assert!(p[1] <= 0.0041, "contact {p:?} outside the region");
            }
        }
    }
}
