//! The sampler: contact pairs by antipodal ray casting, approaches around the grasp axis,
//! collision and containment checks against the object, quality and reachability.

use langshape_geometry::frames::{pose_to_row_major, rotation_from_axes};
use langshape_geometry::gripper::{GripperBox, GripperConfig, grasp_axes};
use langshape_geometry::{Mesh, Pose, SeedKey, SurfaceSampler};
use nalgebra::{Point3, Translation3, Vector3};
use parry3d::math::{Pose as ParryPose, Vector};
use parry3d::query::{PointQuery, Ray};
use parry3d::shape::{CompositeShapeRef, TriMesh, TriMeshFlags};

use crate::quality::{ferrari_canny_l1, force_closure_mu, perpendicular};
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
    Free,
    /// A box (swept along the approach) touches the surface.
    Collides,
    /// A box lies entirely inside the closed mesh: `intersection_test` cannot see it.
    Inside,
}

/// The grasps of one part.
#[derive(Debug, Clone, PartialEq)]
pub struct PartGrasps {
    pub part_label: u8,
    pub grasps: Vec<GraspRecord>,
    pub trials: u32,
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
    /// Approaches (not trials) rejected for a collision or a box inside the object.
    pub approach_collides: u32,
    pub approach_inside: u32,
}

impl<'m> GraspScene<'m> {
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
        let max_open = gripper.max_opening_m;
        let cone_cos = 1.0 / (1.0 + params.sampling_friction * params.sampling_friction).sqrt();
        let angles = &params.approach_angles_rad;
        let target = params.grasps_per_part as usize;
        let mut grasps: Vec<GraspRecord> = Vec::with_capacity(target);
        let (mut trials, mut last_kept_trial) = (0u32, 0u32);
        let mut rejected = Rejections::default();
        while trials < params.max_trials_per_part && grasps.len() < target {
            trials += 1;
            let Some(s) = sampler.sample(&mut rng) else {
                break;
            };
            let n_a = s.normal;
            // Axis uniformly inside the sampling cone around the inward normal.
            let inward = -n_a;
            let t1 = perpendicular(&inward);
            let t2 = inward.cross(&t1);
            let cos_t = rng.range(cone_cos, 1.0);
            let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
            let phi = rng.range(0.0, std::f64::consts::TAU);
            let axis = inward * cos_t + (t1 * phi.cos() + t2 * phi.sin()) * sin_t;
            // The far jaw closes from the gripper's full opening towards the first contact;
            // it stops at the first surface it meets.
            let origin = s.point + axis * max_open;
            let reach = max_open - params.min_contact_distance_m;
            let Some((face_b, t)) = self.cast(&origin, &(-axis), reach) else {
                rejected.no_far_contact += 1;
                continue;
            };
            if self.face_labels[face_b as usize] != part_label {
                rejected.other_part += 1;
                continue;
            }
            let tri_b = self.mesh.triangles[face_b as usize];
            let n_b = self.mesh.triangle_normal(tri_b);
            // An outward normal facing away from the jaw means the jaw started inside the
            // material: the object is thicker than the opening along this line.
            if n_b.dot(&axis) <= 0.0 {
                rejected.too_thick += 1;
                continue;
            }
            let [a0, a1, a2] = self.mesh.triangle_points(tri_b);
            let mut b = origin - axis * t;
            // Refine the f32 hit on the triangle's plane in f64.
            let nb_raw = (a1 - a0).cross(&(a2 - a0));
            let denom = nb_raw.dot(&axis);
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
                continue;
            }
            let v = (b - a) / width;
            // The line must sit in the far contact's sampling cone too (it sits in the first
            // one by construction).
            if v.dot(&n_b) < cone_cos {
                rejected.outside_cone += 1;
                continue;
            }
            let mu = force_closure_mu(&a.coords, &n_a, &b.coords, &n_b);
            let open = (width + 2.0 * params.pregrasp_clearance_m).min(max_open);
            let centre = Point3::from((a.coords + b.coords) * 0.5);
            // Reference approach: perpendicular to the axis, towards the object's centre.
            let to_centre = self.centre - centre;
            let mut x0 = to_centre - v * to_centre.dot(&v);
            if x0.norm() < 1e-9 {
                x0 = perpendicular(&v);
            }
            let x0 = x0.normalize();
            let z0 = x0.cross(&v);
            let start = rng.below(angles.len() as u64) as usize;
            // Every approach's (swept) finger contains the same small box around the jaw
            // line, so if that box touches the surface no approach can be free: one cheap
            // test per finger instead of one per approach. Exact, so results are unchanged.
            if self.jaw_blocked(gripper, params, &centre, &v, &x0, &z0, open) {
                rejected.no_free_approach += 1;
                continue;
            }
            // The swept hand depends on the opening, so one per contact pair, built only for
            // pairs that pass every cheap test above.
            let mut h: Option<Hand> = None;
            let mut kept_here = 0u32;
            for k in 0..angles.len() {
                let angle = angles[(start + k) % angles.len()];
                let x = x0 * angle.cos() + z0 * angle.sin();
                let z = x.cross(&v);
                let object_from_grasp = Pose::from_parts(
                    Translation3::from(centre.coords),
                    rotation_from_axes(x, v, z),
                );
                let hand = h.get_or_insert_with(|| hand(gripper, open, params.approach_distance_m));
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
                let q = object_from_grasp.rotation.quaternion();
                let since = if kept_here == 0 {
                    trials - last_kept_trial
                } else {
                    0
                };
                grasps.push(GraspRecord {
                    object_id: object_id.to_string(),
                    part_label,
                    grasp_index: grasps.len() as u32,
                    position_m: arr3(&centre.coords),
                    orientation_xyzw: [q.i, q.j, q.k, q.w],
                    object_from_grasp: pose_to_row_major(&object_from_grasp),
                    width_m: width,
                    open_width_m: open,
                    contact_a_m: arr3(&a.coords),
                    contact_b_m: arr3(&b.coords),
                    normal_a: arr3(&n_a),
                    normal_b: arr3(&n_b),
                    face_a: s.face,
                    face_b,
                    approach_angle_rad: angle,
                    force_closure_mu: mu,
                    ferrari_canny_l1: ferrari_canny_l1(
                        &n_a,
                        &n_b,
                        params.quality_friction,
                        params.friction_cone_faces,
                    ),
                    trial_index: trials,
                    trials_since_previous: since,
                    part_trials: 0,
                    part_trial_cap_reached: false,
                    reachable: reachability(
                        hand,
                        &object_from_grasp,
                        world_from_object,
                        params.table_clearance_m,
                    ),
                    sim_success: None,
                    sim_lift_m: None,
                    sim_slip_m: None,
                });
                kept_here += 1;
                if kept_here >= params.max_grasps_per_pair || grasps.len() >= target {
                    break;
                }
            }
            if kept_here > 0 {
                last_kept_trial = trials;
            } else {
                rejected.no_free_approach += 1;
            }
        }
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
}

/// The grasp frame's axes of a record's `object_from_grasp` (x approach, y closing, z).
pub fn record_axes(r: &GraspRecord) -> [Vector3<f64>; 3] {
    grasp_axes(&langshape_geometry::pose_from_row_major(
        &r.object_from_grasp,
    ))
}
