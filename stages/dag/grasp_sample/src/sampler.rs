//! The sampler: contact pairs by antipodal ray casting, approaches around the grasp axis,
//! collision and containment checks against the object, quality and reachability.

use langshape_geometry::directions::{in_cone, perpendicular};
use langshape_geometry::frames::{pose_to_row_major, rotation_from_axes};
use langshape_geometry::gripper::{GripperBox, GripperConfig, grasp_axes};
use langshape_geometry::{Mesh, Pose, SeedKey, SurfaceSample, SurfaceSampler};
use nalgebra::{Point3, Translation3, Vector3};
use parry3d::math::{Pose as ParryPose, Vector};
use parry3d::query::{PointQuery, Ray};
use parry3d::shape::{CompositeShapeRef, TriMesh, TriMeshFlags};

use crate::quality::{ferrari_canny_l1, force_closure_mu};
use crate::sat::box_hits_mesh;
use crate::{GraspError, GraspParams, GraspRecord};

/// The stage name in every random stream's key.
pub const STAGE: &str = "grasp_sample";

/// One object prepared for sampling: its mesh, face labels and BVH (built once, shared by
/// every part).
pub struct GraspScene<'m> {
    mesh: &'m Mesh,
    face_labels: &'m [u8],
    /// Oriented so `contains_point` can tell a finger inside a closed mesh from one outside.
    trimesh: TriMesh,
    centre: Point3<f64>,
}

/// Outcome of checking the gripper at one pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GripperVerdict {
    /// No box touches the surface or lies inside the object.
    Free,
    /// A box (swept along the approach) touches the surface.
    Collides,
    /// A box lies entirely inside the closed mesh: `intersection_test` cannot see it.
    Inside,
}

/// The grasps of one part.
#[derive(Debug, Clone, PartialEq)]
pub struct PartGrasps {
    /// The part's GLOBAL label.
    pub part_label: u8,
    /// The kept grasps, in the order they were found.
    pub grasps: Vec<GraspRecord>,
    /// Surface points drawn (trials), kept or not.
    pub trials: u32,
    /// Whether the trials ran out before `grasps_per_part` grasps were kept.
    pub trial_cap_reached: bool,
    /// Why trials were turned down (diagnostics for tuning and the bench).
    pub rejected: Rejections,
}

/// Counts of rejected trials (and of approaches, for the gripper checks) by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rejections {
    /// The far jaw met no surface within the opening.
    pub no_far_contact: u32,
    /// The far contact lies on another part.
    pub other_part: u32,
    /// The far jaw would start inside material (the object is thicker than the opening).
    pub too_thick: u32,
    /// Contacts closer than the minimum distance.
    pub too_close: u32,
    /// The contact line leaves the far contact's friction cone.
    pub outside_cone: u32,
    /// Contact pairs for which no approach was collision-free.
    pub no_free_approach: u32,
    /// Approaches (not trials) rejected for a collision.
    pub approach_collides: u32,
    /// Approaches (not trials) rejected for a box wholly inside the object.
    pub approach_inside: u32,
}

impl<'m> GraspScene<'m> {
    /// Prepares `mesh` (object frame, metres) with one GLOBAL label per face: checks the
    /// labels and the mesh, and builds the oriented BVH.
    pub fn new(mesh: &'m Mesh, face_labels: &'m [u8]) -> Result<Self, GraspError> {
        if face_labels.len() != mesh.triangles.len() {
            return Err(GraspError::LabelCount {
                labels: face_labels.len(),
                faces: mesh.triangles.len(),
            });
        }
        mesh.validate()?;
        let vertices = mesh
            .vertices
            .iter()
            .map(|v| Vector::new(v[0], v[1], v[2]))
            .collect();
        let trimesh = TriMesh::with_flags(vertices, mesh.triangles.clone(), TriMeshFlags::ORIENTED)
            .map_err(|_| GraspError::Mesh(langshape_geometry::MeshError::NoTriangles))?;
        let c = mesh.aabb().center();
        Ok(Self {
            mesh,
            face_labels,
            trimesh,
            centre: Point3::new(c[0], c[1], c[2]),
        })
    }

    /// Checks the gripper's boxes (each already swept back along the approach) at
    /// `object_from_grasp`: a collision with the surface, or a box wholly inside the mesh.
    pub fn check_gripper(&self, object_from_grasp: &Pose, boxes: &[GripperBox]) -> GripperVerdict {
        for b in boxes {
            let object_from_box = object_from_grasp * b.grasp_from_box;
            let r = object_from_box.rotation.to_rotation_matrix().into_inner();
            let c = Point3::from(object_from_box.translation.vector);
            if box_hits_mesh(self.mesh, &self.trimesh, &r, &c, &b.half_extents_m) {
                return GripperVerdict::Collides;
            }
        }
        // No box touches the surface, so each is wholly inside or wholly outside a closed
        // mesh (`intersection_test` is false for a box inside): one point per box decides.
        for b in boxes {
            let c = (object_from_grasp * b.grasp_from_box).translation.vector;
            let p = Vector::new(c.x as f32, c.y as f32, c.z as f32);
            if self.trimesh.contains_point(&ParryPose::IDENTITY, p) {
                return GripperVerdict::Inside;
            }
        }
        GripperVerdict::Free
    }

    /// Whether the region every approach's fingers share (a square prism around the jaw
    /// line at each finger) touches the surface.
    #[allow(clippy::too_many_arguments)]
    fn jaw_blocked(
        &self,
        gripper: &GripperConfig,
        params: &GraspParams,
        centre: &Point3<f64>,
        y: &Vector3<f64>,
        x0: &Vector3<f64>,
        z0: &Vector3<f64>,
        open_m: f64,
    ) -> bool {
        let r = gripper
            .finger_bite_m
            .min(0.5 * gripper.finger_width_m)
            .min(gripper.finger_length_m - gripper.finger_bite_m + params.approach_distance_m)
            * std::f64::consts::FRAC_1_SQRT_2;
        if r <= 0.0 {
            return false;
        }
        let rot = nalgebra::Matrix3::from_columns(&[*x0, *y, *z0]);
        let h = [r, 0.5 * gripper.finger_thickness_m, r];
        let offset = 0.5 * open_m.min(gripper.max_opening_m) + 0.5 * gripper.finger_thickness_m;
        [-offset, offset]
            .iter()
            .any(|s| box_hits_mesh(self.mesh, &self.trimesh, &rot, &(centre + y * *s), &h))
    }

    /// First surface hit from `origin` along `dir` (unit) within `max_m`: (face, distance).
    fn cast(&self, origin: &Point3<f64>, dir: &Vector3<f64>, max_m: f64) -> Option<(u32, f64)> {
        let ray = Ray::new(
            Vector::new(origin.x as f32, origin.y as f32, origin.z as f32),
            Vector::new(dir.x as f32, dir.y as f32, dir.z as f32),
        );
        CompositeShapeRef(&self.trimesh)
            .cast_local_ray(&ray, max_m as f32, false)
            .map(|(face, t)| (face, t as f64))
    }
}

/// The gripper's boxes at one opening, each swept back along the final approach.
struct Hand {
    boxes: [GripperBox; 3],
}

fn hand(gripper: &GripperConfig, opening_m: f64, approach_m: f64) -> Hand {
    Hand {
        boxes: gripper.boxes(opening_m).map(|b| b.swept_back(approach_m)),
    }
}

/// Whether every corner of the swept gripper stays above the table in each placement.
fn reachability(
    hand: &Hand,
    object_from_grasp: &Pose,
    world_from_object: &[Pose],
    clearance_m: f64,
) -> Vec<bool> {
    world_from_object
        .iter()
        .map(|w| {
            let world_from_grasp = w * object_from_grasp;
            hand.boxes.iter().all(|b| {
                b.corners_grasp()
                    .iter()
                    .all(|c| (world_from_grasp * c).z >= clearance_m)
            })
        })
        .collect()
}

fn arr3(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Samples grasps on every listed part of one object (the BVH is built once).
#[allow(clippy::too_many_arguments)]
pub fn sample_object_grasps(
    mesh: &Mesh,
    face_labels: &[u8],
    part_labels: &[u8],
    world_from_object: &[Pose],
    gripper: &GripperConfig,
    params: &GraspParams,
    build_seed: u64,
    object_id: &str,
) -> Result<Vec<PartGrasps>, GraspError> {
    let scene = GraspScene::new(mesh, face_labels)?;
    part_labels
        .iter()
        .map(|&p| scene.sample_part(p, world_from_object, gripper, params, build_seed, object_id))
        .collect()
}

/// The fixed inputs of one part's sampling, shared by its trials.
struct PartRequest<'a> {
    /// GLOBAL label of the part.
    part_label: u8,
    /// The object's table placements, for reachability.
    world_from_object: &'a [Pose],
    /// The gripper whose boxes are checked.
    gripper: &'a GripperConfig,
    /// The sampler settings.
    params: &'a GraspParams,
    /// The object's id, for the records.
    object_id: &'a str,
    /// Cosine of the sampling cone's half-angle, atan(`params.sampling_friction`).
    cone_cos: f64,
}

/// Two antipodal contacts on the part, found from one surface sample.
struct ContactPair {
    /// The sampled contact (object frame, m).
    a: Point3<f64>,
    /// Outward normal at `a`.
    n_a: Vector3<f64>,
    /// The face `a` lies on.
    face_a: u32,
    /// The far jaw's contact, refined on its triangle's plane (object frame, m).
    b: Point3<f64>,
    /// Outward normal of `b`'s face.
    n_b: Vector3<f64>,
    /// The face `b` lies on.
    face_b: u32,
    /// Distance between the contacts, m.
    width_m: f64,
    /// Unit closing direction from `a` to `b` (the grasp frame's y axis).
    y: Vector3<f64>,
}

/// Where a contact pair's approaches start from: the jaw centre, the opening, and the
/// reference approach `x0` (perpendicular to the jaw line, towards the object's centre) with
/// `z0 = x0 x y`, all in the object frame.
struct PairFrame {
    /// Midpoint of the contacts.
    centre: Point3<f64>,
    /// Jaw opening during the approach, m.
    open_m: f64,
    /// Unit reference approach.
    x0: Vector3<f64>,
    /// Unit `x0 x y`.
    z0: Vector3<f64>,
}

/// The sampling cost of one part so far, for the records' trial counts.
struct TrialCount {
    /// Trials drawn so far, this one included.
    trials: u32,
    /// The last trial that kept a grasp (0 before any).
    last_kept_trial: u32,
}

impl GraspScene<'_> {
    /// Samples up to `params.grasps_per_part` grasps on the faces labelled `part_label`.
    pub fn sample_part(
        &self,
        part_label: u8,
        world_from_object: &[Pose],
        gripper: &GripperConfig,
        params: &GraspParams,
        build_seed: u64,
        object_id: &str,
    ) -> Result<PartGrasps, GraspError> {
        params.validate()?;
        gripper.validate()?;
        let faces: Vec<u32> = (0..self.face_labels.len() as u32)
            .filter(|&f| self.face_labels[f as usize] == part_label)
            .collect();
        let sampler = SurfaceSampler::over_faces(self.mesh, faces);
        if sampler.is_empty() {
            return Err(GraspError::EmptyPart { part_label });
        }
        let mut rng = SeedKey {
            build_seed,
            stage: STAGE,
            object_id,
            part: part_label as i64,
            index: 0,
        }
        .rng();
        let req = PartRequest {
            part_label,
            world_from_object,
            gripper,
            params,
            object_id,
            cone_cos: 1.0 / (1.0 + params.sampling_friction * params.sampling_friction).sqrt(),
        };
        let angles = &params.approach_angles_rad;
        let target = params.grasps_per_part as usize;
        let mut grasps: Vec<GraspRecord> = Vec::with_capacity(target);
        let mut count = TrialCount {
            trials: 0,
            last_kept_trial: 0,
        };
        let mut rejected = Rejections::default();
        while count.trials < params.max_trials_per_part && grasps.len() < target {
            count.trials += 1;
            let Some(s) = sampler.sample(&mut rng) else {
                break;
            };
            // Axis uniformly inside the sampling cone around the inward normal.
            let axis = in_cone(&(-s.normal), req.cone_cos, &mut rng);
            let Some(pair) = self.contact_pair(&req, &s, &axis, &mut rejected) else {
                continue;
            };
            let frame = self.pair_frame(&req, &pair);
            let start = rng.below(angles.len() as u64) as usize;
            // Every approach's (swept) finger contains the same small box around the jaw
            // line, so if that box touches the surface no approach can be free: one cheap
            // test per finger instead of one per approach. Exact, so results are unchanged.
            if self.jaw_blocked(
                gripper,
                params,
                &frame.centre,
                &pair.y,
                &frame.x0,
                &frame.z0,
                frame.open_m,
            ) {
                rejected.no_free_approach += 1;
                continue;
            }
            let kept_here = self.approaches(
                &req,
                &pair,
                &frame,
                start,
                &count,
                &mut grasps,
                &mut rejected,
            );
            if kept_here > 0 {
                count.last_kept_trial = count.trials;
            } else {
                rejected.no_free_approach += 1;
            }
        }
        let trials = count.trials;
        let cap = grasps.len() < target;
        for g in &mut grasps {
            g.part_trials = trials;
            g.part_trial_cap_reached = cap;
        }
        Ok(PartGrasps {
            part_label,
            grasps,
            trials,
            trial_cap_reached: cap,
            rejected,
        })
    }

    /// The far contact for a surface sample `s` and a grasp axis `axis` (unit, into the
    /// object), or `None` with the reason counted in `rejected`.
    fn contact_pair(
        &self,
        req: &PartRequest<'_>,
        s: &SurfaceSample,
        axis: &Vector3<f64>,
        rejected: &mut Rejections,
    ) -> Option<ContactPair> {
        let params = req.params;
        let max_open = req.gripper.max_opening_m;
        let n_a = s.normal;
        // The far jaw closes from the gripper's full opening towards the first contact;
        // it stops at the first surface it meets.
        let origin = s.point + axis * max_open;
        let reach = max_open - params.min_contact_distance_m;
        let Some((face_b, t)) = self.cast(&origin, &(-axis), reach) else {
            rejected.no_far_contact += 1;
            return None;
        };
        if self.face_labels[face_b as usize] != req.part_label {
            rejected.other_part += 1;
            return None;
        }
        let tri_b = self.mesh.triangles[face_b as usize];
        let n_b = self.mesh.triangle_normal(tri_b);
        // An outward normal facing away from the jaw means the jaw started inside the
        // material: the object is thicker than the opening along this line.
        if n_b.dot(axis) <= 0.0 {
            rejected.too_thick += 1;
            return None;
        }
        let [a0, a1, a2] = self.mesh.triangle_points(tri_b);
        let mut b = origin - axis * t;
        // Refine the f32 hit on the triangle's plane in f64.
        let nb_raw = (a1 - a0).cross(&(a2 - a0));
        let denom = nb_raw.dot(axis);
        if denom.abs() > 1e-12 {
            let tp = nb_raw.dot(&(a0 - origin)) / -denom;
            if (tp - t).abs() < 1e-4 {
                b = origin - axis * tp;
            }
        }
        let a = s.point;
        let width = (b - a).norm();
        if width < params.min_contact_distance_m || width > max_open {
            rejected.too_close += 1;
            return None;
        }
        let v = (b - a) / width;
        // The line must sit in the far contact's sampling cone too (it sits in the first
        // one by construction).
        if v.dot(&n_b) < req.cone_cos {
            rejected.outside_cone += 1;
            return None;
        }
        Some(ContactPair {
            a,
            n_a,
            face_a: s.face,
            b,
            n_b,
            face_b,
            width_m: width,
            y: v,
        })
    }

    /// The jaw centre, the pre-grasp opening and the reference approach of a contact pair.
    fn pair_frame(&self, req: &PartRequest<'_>, pair: &ContactPair) -> PairFrame {
        let (a, b, v) = (&pair.a, &pair.b, &pair.y);
        let open =
            (pair.width_m + 2.0 * req.params.pregrasp_clearance_m).min(req.gripper.max_opening_m);
        let centre = Point3::from((a.coords + b.coords) * 0.5);
        // Reference approach: perpendicular to the axis, towards the object's centre.
        let to_centre = self.centre - centre;
        let mut x0 = to_centre - v * to_centre.dot(v);
        if x0.norm() < 1e-9 {
            x0 = perpendicular(v);
        }
        let x0 = x0.normalize();
        let z0 = x0.cross(v);
        PairFrame {
            centre,
            open_m: open,
            x0,
            z0,
        }
    }

    /// Tries the approaches around a contact pair's jaw line from angle index `start` on,
    /// keeping the free ones (at most `max_grasps_per_pair`, and no more than the part
    /// needs); returns how many it kept.
    #[allow(clippy::too_many_arguments)]
    fn approaches(
        &self,
        req: &PartRequest<'_>,
        pair: &ContactPair,
        frame: &PairFrame,
        start: usize,
        count: &TrialCount,
        grasps: &mut Vec<GraspRecord>,
        rejected: &mut Rejections,
    ) -> u32 {
        let params = req.params;
        let angles = &params.approach_angles_rad;
        let target = params.grasps_per_part as usize;
        let v = pair.y;
        let (x0, z0) = (frame.x0, frame.z0);
        // The swept hand depends on the opening, so one per contact pair, built only for
        // pairs that pass every cheap test above.
        let mut h: Option<Hand> = None;
        let mut kept_here = 0u32;
        for k in 0..angles.len() {
            let angle = angles[(start + k) % angles.len()];
            let x = x0 * angle.cos() + z0 * angle.sin();
            let z = x.cross(&v);
            let object_from_grasp = Pose::from_parts(
                Translation3::from(frame.centre.coords),
                rotation_from_axes(x, v, z),
            );
            let hand = h
                .get_or_insert_with(|| hand(req.gripper, frame.open_m, params.approach_distance_m));
            match self.check_gripper(&object_from_grasp, &hand.boxes) {
                GripperVerdict::Free => {}
                GripperVerdict::Collides => {
                    rejected.approach_collides += 1;
                    continue;
                }
                GripperVerdict::Inside => {
                    rejected.approach_inside += 1;
                    continue;
                }
            }
            let since = if kept_here == 0 {
                count.trials - count.last_kept_trial
            } else {
                0
            };
            let record = grasp_record(
                req,
                pair,
                frame,
                hand,
                &object_from_grasp,
                angle,
                count.trials,
                since,
                grasps.len() as u32,
            );
            grasps.push(record);
            kept_here += 1;
            if kept_here >= params.max_grasps_per_pair || grasps.len() >= target {
                break;
            }
        }
        kept_here
    }
}

/// The record of one kept grasp (its part totals are filled in when the part is done).
#[allow(clippy::too_many_arguments)]
fn grasp_record(
    req: &PartRequest<'_>,
    pair: &ContactPair,
    frame: &PairFrame,
    hand: &Hand,
    object_from_grasp: &Pose,
    angle: f64,
    trial_index: u32,
    since: u32,
    grasp_index: u32,
) -> GraspRecord {
    let params = req.params;
    let (a, b, n_a, n_b) = (&pair.a, &pair.b, &pair.n_a, &pair.n_b);
    let q = object_from_grasp.rotation.quaternion();
    GraspRecord {
        object_id: req.object_id.to_string(),
        part_label: req.part_label,
        grasp_index,
        position_m: arr3(&frame.centre.coords),
        orientation_xyzw: [q.i, q.j, q.k, q.w],
        object_from_grasp: pose_to_row_major(object_from_grasp),
        width_m: pair.width_m,
        open_width_m: frame.open_m,
        contact_a_m: arr3(&a.coords),
        contact_b_m: arr3(&b.coords),
        normal_a: arr3(n_a),
        normal_b: arr3(n_b),
        face_a: pair.face_a,
        face_b: pair.face_b,
        approach_angle_rad: angle,
        force_closure_mu: force_closure_mu(&a.coords, n_a, &b.coords, n_b),
        ferrari_canny_l1: ferrari_canny_l1(
            n_a,
            n_b,
            params.quality_friction,
            params.friction_cone_faces,
        ),
        trial_index,
        trials_since_previous: since,
        part_trials: 0,
        part_trial_cap_reached: false,
        reachable: reachability(
            hand,
            object_from_grasp,
            req.world_from_object,
            params.table_clearance_m,
        ),
        sim_success: None,
        sim_lift_m: None,
        sim_slip_m: None,
    }
}

/// The grasp frame's axes of a record's `object_from_grasp` (x approach, y closing, z).
pub fn record_axes(r: &GraspRecord) -> [Vector3<f64>; 3] {
    grasp_axes(&langshape_geometry::pose_from_row_major(
        &r.object_from_grasp,
    ))
}
