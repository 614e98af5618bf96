//! Alignment of ShapeNet-part annotation points to the mesh: 24 axis-permutation candidates
//! initialised from bounding boxes, a short coarse ICP for each (successive halving), a
//! refining ICP on a subsample for the best few distinct hypotheses, ranking on all points, and
//! a final polish of the winner on all points.
//!
//! The ICP is trimmed similarity ICP (Umeyama). Annotation points are matched to the closest
//! point on the mesh (the face of the nearest of `mesh_samples` surface samples, then the exact
//! closest point on that face, which removes the sampling grain). The coarse stage, which
//! starts far from the optimum, is also symmetric: mesh samples are matched back to their
//! nearest annotation point, because with a free scale one-way ICP from a poor start can lower
//! its error by shrinking the points onto a part of the mesh, which a symmetric error does not
//! reward. The score that ranks hypotheses is symmetric for the same reason; refinement and
//! polish are one-way (see there). Both k-d trees are built once per object (mesh samples in
//! the object frame, annotation points in their own frame) and queried through the current
//! transform.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use langshape_geometry::{Aabb3, Mesh, SeedKey, Similarity, SurfaceSampler};
use nalgebra::{Matrix3, Vector3};

use crate::error::TransferError;
use crate::geom::{
    Covariance, PairSums, Sim, axis_rotations, check_extent, closest_point_on_triangle,
    points_bbox, referenced_bbox, umeyama, vertex,
};
use crate::params::TransferParams;

/// Stage name of every random stream of this crate.
pub const STAGE: &str = "label_transfer";
/// `SeedKey::index` of the mesh-surface samples used as the ICP target.
const STREAM_MESH_SAMPLES: u64 = 0;
/// `SeedKey::index` of the annotation shuffle whose prefixes are the coarse and refine subsets.
const STREAM_COARSE_SUBSAMPLE: u64 = 1;
/// Robust scores truncate squared distances at this many inlier distances, so a few far points
/// (or a mesh interior that the annotation never covered) cannot decide between candidates.
const SCORE_CAP_INLIERS: f64 = 5.0;
/// Two hypotheses whose annotation bounding-box corners lie within this fraction of the mesh
/// diagonal of each other are the same pose (for de-duplication and the runner-up).
const SAME_POSE_RATIO: f64 = 0.1;
/// Refined hypotheses whose scores are within this relative band are tied; fitness, then the
/// candidate index, decides. Near-symmetric objects land here.
const SCORE_TIE_RATIO: f64 = 0.01;
/// Coarse candidates scoring worse than this multiple of the best are not refined.
const COARSE_KEEP_RATIO: f64 = 3.0;
/// A mirrored hypothesis must beat the best proper one's score by this fraction, in the coarse
/// stage to be refined and refined to win.
const MIRROR_MARGIN: f64 = 0.1;
/// Coarse iterations every candidate gets before the worst are dropped.
const COARSE_PRUNE_AFTER: usize = 2;
/// Candidates that get the remaining coarse iterations.
const COARSE_SURVIVORS: usize = 8;

/// The result of [`align`].
#[derive(Debug, Clone, PartialEq)]
pub struct Alignment {
    /// Maps annotation points into the mesh's object frame (metres), after the reflection
    /// `x -> -x` when `mirrored`.
    pub object_from_annotation: Similarity,
    /// Whether the annotation relates to the mesh by a reflection (an improper map): then
    /// `object_from_annotation` applies to the points mirrored in x.
    pub mirrored: bool,
    /// RMSE of all annotation points to the mesh surface after alignment, metres.
    pub rmse_m: f64,
    /// Fraction of annotation points within the inlier distance of the surface.
    pub fitness: f64,
    /// Index of the axis-permutation candidate that won: 0..24 proper, 24..48 mirrored.
    pub candidate: usize,
    /// Iterations of the winner's refinement plus its polish (coarse iterations not counted).
    pub iterations: usize,
    /// The symmetric, truncated RMSE (the ranking score) of the returned pose, metres.
    pub score_rmse_m: f64,
    /// Score (before the polish) of the best refined hypothesis that is a different pose from
    /// the winner; close to `score_rmse_m` means a near-symmetric, ambiguous object. `None`
    /// when every refined hypothesis converged to the winner's pose.
    pub runner_up_score_rmse_m: Option<f64>,
}

impl Alignment {
    /// Quality gate: fails with [`TransferError::PoorAlignment`] when RMSE / `bbox_diagonal_m`
    /// exceeds `max_rmse_ratio` or fitness is below `min_fitness`, so the caller can quarantine.
    pub fn check(
        &self,
        params: &TransferParams,
        bbox_diagonal_m: f64,
    ) -> Result<(), TransferError> {
        let max_rmse_m = params.max_rmse_ratio * bbox_diagonal_m;
        let ok = self.rmse_m.is_finite()
            && self.rmse_m <= max_rmse_m
            && self.fitness >= params.min_fitness;
        if ok {
            Ok(())
        } else {
            Err(TransferError::PoorAlignment {
                rmse_m: self.rmse_m,
                fitness: self.fitness,
                max_rmse_m,
                min_fitness: params.min_fitness,
            })
        }
    }

    /// Maps annotation points into the object frame (the reflection first when `mirrored`).
    pub fn transform_points(&self, points_in_annotation: &[[f64; 3]]) -> Vec<[f64; 3]> {
        points_in_annotation
            .iter()
            .map(|p| {
                let p = if self.mirrored { mirror(*p) } else { *p };
                let q = self
                    .object_from_annotation
                    .transform_point(&nalgebra::Point3::new(p[0], p[1], p[2]));
                [q.x, q.y, q.z]
            })
            .collect()
    }

    /// The whole map from annotation to object frame as a homogeneous 4x4 (its determinant
    /// negative when `mirrored`).
    pub fn object_from_annotation_matrix(&self) -> nalgebra::Matrix4<f64> {
        let m = self.object_from_annotation.to_homogeneous();
        if self.mirrored {
            m * nalgebra::Matrix4::from_diagonal(&nalgebra::Vector4::new(-1.0, 1.0, 1.0, 1.0))
        } else {
            m
        }
    }
}

pub(crate) type Tree = ImmutableKdTree<f32, 3>;

// Nearest-neighbour queries made by this thread's alignments (tests measure cost with it,
// independent of machine load).
#[cfg(test)]
thread_local! {
    pub(crate) static QUERIES: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

#[inline]
fn count_query() {
    #[cfg(test)]
    QUERIES.with(|q| q.set(q.get() + 1));
}

/// Builds a k-d tree serially: the pipeline parallelises across objects, and kiddo would
/// otherwise switch to rayon for large inputs.
pub(crate) fn build_tree(what: &'static str, points: &[[f32; 3]]) -> Result<Tree, TransferError> {
    Tree::builder()
        .with_serial_construction()
        .build_from_slice(points)
        .map_err(|e| TransferError::KdTree {
            what,
            reason: e.to_string(),
        })
}

#[inline]
fn to_f32(p: &Vector3<f64>) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

/// Reusable per-direction pair buffers; cleared, never shrunk, between iterations.
#[derive(Default)]
struct Pairs {
    src: Vec<Vector3<f64>>,
    dst: Vec<Vector3<f64>>,
    d2: Vec<f64>,
}

impl Pairs {
    fn clear(&mut self) {
        self.src.clear();
        self.dst.clear();
        self.d2.clear();
    }

    fn push(&mut self, src: Vector3<f64>, dst: Vector3<f64>, d2: f64) {
        self.src.push(src);
        self.dst.push(dst);
        self.d2.push(d2);
    }

    /// Mean of the squared distances truncated at `cap2`; 0 for no pairs.
    fn truncated_mse(&self, cap2: f64) -> f64 {
        if self.d2.is_empty() {
            return 0.0;
        }
        self.d2.iter().map(|&d| d.min(cap2)).sum::<f64>() / self.d2.len() as f64
    }
}

/// The ICP target, shared by both handednesses of the annotation: area-weighted surface
/// samples with their faces, and their k-d tree.
struct MeshSide {
    tree: Tree,
    samples: Vec<Vector3<f64>>,
    sample_faces: Vec<u32>,
}

/// Everything fixed for one object and one handedness of its annotation during the ICP.
struct Problem<'a> {
    mesh: &'a Mesh,
    side: &'a MeshSide,
    points: Vec<Vector3<f64>>,
    points_tree: Tree,
    points_bbox: Aabb3,
    inlier_m: f64,
    cap2: f64,
    outlier_factor: f64,
    refine_scale: bool,
    /// Convergence: largest bounding-box corner step, metres.
    tol_m: f64,
}

/// Which pairs an ICP stage uses and how long it runs.
struct Schedule<'s> {
    /// Annotation point indices matched to the mesh.
    fwd: &'s [u32],
    /// Leading mesh samples matched back to the annotation points.
    rev: usize,
    iterations: usize,
    /// Descent-only (approximate) nearest neighbours: the coarse stage only ranks candidates,
    /// most of whose points are far from the surface, where exact queries backtrack the most.
    approx: bool,
}

/// The two pair buffers, allocated once per object and reused by every iteration.
#[derive(Default)]
struct Buffers {
    f: Pairs,
    r: Pairs,
}

/// What one ICP run ended with.
#[derive(Debug, Clone, Copy)]
struct Run {
    sim: Sim,
    iterations: usize,
    /// Score of the last correspondence step (of the pose before the last update).
    score_m: f64,
}

impl Problem<'_> {
    /// Closest point on the mesh surface near `p` (object frame), and its squared distance.
    #[inline]
    fn closest_on_mesh(&self, p: &Vector3<f64>, approx: bool) -> (Vector3<f64>, f64) {
        count_query();
        let q = to_f32(p);
        let query = self.side.tree.query(&q);
        let k = if approx {
            query
                .nearest_one::<SquaredEuclidean<f32>>()
                .approx()
                .execute()
                .item
        } else {
            query.nearest_one::<SquaredEuclidean<f32>>().execute().item
        } as usize;
        let sample = self.side.samples[k];
        let tri = self.mesh.triangles[self.side.sample_faces[k] as usize];
        let q = closest_point_on_triangle(
            p,
            &vertex(self.mesh, tri[0]),
            &vertex(self.mesh, tri[1]),
            &vertex(self.mesh, tri[2]),
        )
        .unwrap_or(sample);
        // The exact closest point on the sample's face is never farther than the sample itself.
        (q, (q - p).norm_squared())
    }

    /// Fills both pair buffers for pose `sim`: forward pairs for the annotation indices
    /// `sched.fwd`, reverse pairs for the first `sched.rev` mesh samples.
    fn correspond(&self, sim: &Sim, sched: &Schedule, b: &mut Buffers) {
        let (f, r) = (&mut b.f, &mut b.r);
        f.clear();
        r.clear();
        for &i in sched.fwd {
            let a = self.points[i as usize];
            let p = sim.apply(&a);
            let (q, d2) = self.closest_on_mesh(&p, sched.approx);
            f.push(a, q, d2);
        }
        for m in &self.side.samples[..sched.rev.min(self.side.samples.len())] {
            count_query();
            let pa = to_f32(&sim.apply_inverse(m));
            let query = self.points_tree.query(&pa);
            let k = if sched.approx {
                query
                    .nearest_one::<SquaredEuclidean<f32>>()
                    .approx()
                    .execute()
                    .item
            } else {
                query.nearest_one::<SquaredEuclidean<f32>>().execute().item
            };
            let a = self.points[k as usize];
            let d2 = (sim.apply(&a) - m).norm_squared();
            r.push(a, *m, d2);
        }
    }

    /// Symmetric truncated RMSE of the current pairs (directions weighted equally).
    fn score(&self, f: &Pairs, r: &Pairs) -> f64 {
        let mf = f.truncated_mse(self.cap2);
        if r.d2.is_empty() {
            mf.sqrt()
        } else {
            (0.5 * (mf + r.truncated_mse(self.cap2))).sqrt()
        }
    }

    /// One Umeyama update from the current pairs, trimming each direction at
    /// `max(outlier_factor * its RMSE, inlier distance)`.
    fn update(&self, sim: &Sim, f: &Pairs, r: &Pairs) -> Option<Sim> {
        let thr2 = |p: &Pairs| {
            let rmse = p.truncated_mse(self.cap2).sqrt();
            (self.outlier_factor * rmse).max(self.inlier_m).powi(2)
        };
        let (tf, tr) = (thr2(f), thr2(r));
        let mut sums = PairSums::new();
        for (p, t) in [(f, tf), (r, tr)] {
            for ((s, d), &d2) in p.src.iter().zip(&p.dst).zip(&p.d2) {
                if d2 <= t {
                    sums.add(s, d);
                }
            }
        }
        if sums.count() < 3.0 {
            return None;
        }
        let (ms, md) = sums.means();
        let mut cov = Covariance::new();
        for (p, t) in [(f, tf), (r, tr)] {
            for ((s, d), &d2) in p.src.iter().zip(&p.dst).zip(&p.d2) {
                if d2 <= t {
                    cov.add(&(s - ms), &(d - md));
                }
            }
        }
        umeyama(&ms, &md, &cov, (!self.refine_scale).then_some(sim.s))
    }

    /// Up to `sched.iterations` ICP steps from `sim`; stops early when the pose moves less
    /// than the tolerance or the fit becomes degenerate.
    fn icp(&self, mut sim: Sim, sched: &Schedule, b: &mut Buffers) -> Run {
        let mut score_m = f64::INFINITY;
        let mut done = 0;
        for _ in 0..sched.iterations {
            self.correspond(&sim, sched, b);
            score_m = self.score(&b.f, &b.r);
            done += 1;
            let Some(next) = self.update(&sim, &b.f, &b.r) else {
                break;
            };
            let shift = next.max_corner_shift(&sim, &self.points_bbox);
            sim = next;
            if shift < self.tol_m {
                break;
            }
        }
        Run {
            sim,
            iterations: done,
            score_m,
        }
    }

    /// Quality of `sim` on all points: (RMSE of all annotation points to the surface, fitness,
    /// symmetric score).
    fn evaluate(&self, sim: &Sim, sched: &Schedule, b: &mut Buffers) -> (f64, f64, f64) {
        self.correspond(sim, sched, b);
        let (f, r) = (&b.f, &b.r);
        let n = f.d2.len().max(1) as f64;
        let rmse = (f.d2.iter().sum::<f64>() / n).sqrt();
        let inl2 = self.inlier_m * self.inlier_m;
        let fitness = f.d2.iter().filter(|&&d| d <= inl2).count() as f64 / n;
        (rmse, fitness, self.score(f, r))
    }
}

/// Aligns annotation points to the mesh; see the module documentation for the method.
///
/// Randomness (mesh samples, coarse subsample) comes from `SeedKey { build_seed, stage:
/// "label_transfer", object_id, part: -1, index }` streams, so the result is a pure function of
/// the inputs. A returned alignment has not been quality-checked: call [`Alignment::check`].
pub fn align(
    mesh_in_object: &Mesh,
    points_in_annotation: &[[f64; 3]],
    params: &TransferParams,
    build_seed: u64,
    object_id: &str,
) -> Result<Alignment, TransferError> {
    params.validate()?;
    mesh_in_object.validate()?;
    let (mesh_bbox, points_bbox) = checked_extents(mesh_in_object, points_in_annotation)?;
    let diag_m = mesh_bbox.diagonal();
    let key = |index| SeedKey {
        build_seed,
        stage: STAGE,
        object_id,
        part: -1,
        index,
    };
    let side = MeshSide::new(mesh_in_object, &mesh_bbox, params, key(STREAM_MESH_SAMPLES))?;
    let proper = Problem::new(
        mesh_in_object,
        &side,
        &mesh_bbox,
        points_in_annotation,
        points_bbox,
        params,
    )?;
    let mirrored_points: Vec<[f64; 3]> = points_in_annotation.iter().map(|p| mirror(*p)).collect();
    let mirrored = Problem::new(
        mesh_in_object,
        &side,
        &mesh_bbox,
        &mirrored_points,
        points_bbox_of_mirror(&points_bbox),
        params,
    )?;

    let n = proper.points.len();
    let all: Vec<u32> = (0..n as u32).collect();
    // One seeded shuffle; the coarse and refine subsets are its prefixes (uniform subsets).
    let mut shuffled = all.clone();
    key(STREAM_COARSE_SUBSAMPLE).rng().shuffle(&mut shuffled);
    let coarse_idx = &shuffled[..params.coarse_points.min(n)];
    let refine_idx = &shuffled[..params.refine_points.min(n)];
    let mut buffers = Buffers::default();
    let b = &mut buffers;
    let same_m = SAME_POSE_RATIO * diag_m;
    let rank = Schedule {
        fwd: &all,
        rev: params.reverse_samples,
        iterations: 1,
        approx: false,
    };

    // The 24 proper candidates; the 24 mirrored ones (the annotation reflected, x -> -x) are
    // refined only when their best coarse pose beats the proper one clearly, and win only
    // when they still do refined: on a mirror-symmetric object both fit alike, and the
    // proper pose (which then gives the same labels) is kept.
    let coarse = proper.coarse(coarse_idx, &mesh_bbox, params, b);
    let coarse_mirrored = mirrored.coarse(coarse_idx, &mesh_bbox, params, b);
    let best = |c: &[(usize, Run)]| c.first().map_or(f64::INFINITY, |x| x.1.score_m);
    let consider_mirror = best(&coarse_mirrored) < best(&coarse) * (1.0 - MIRROR_MARGIN);
    let picked = proper.distinct(coarse, params.refine_candidates, same_m);
    let refined = proper.refine(picked, refine_idx, &rank, params, b)?;
    let (winner, runner_up) = proper.winner(&refined, same_m)?;
    let mut chosen = (
        &proper,
        winner.sim,
        winner.candidate,
        winner.iterations,
        runner_up,
        false,
    );
    let refined_mirrored;
    if consider_mirror {
        let picked = mirrored.distinct(coarse_mirrored, params.refine_candidates, same_m);
        refined_mirrored = mirrored.refine(picked, refine_idx, &rank, params, b)?;
        let (w, r) = mirrored.winner(&refined_mirrored, same_m)?;
        if w.score_m < winner.score_m * (1.0 - MIRROR_MARGIN) {
            chosen = (&mirrored, w.sim, w.candidate + 24, w.iterations, r, true);
        }
    }
    let (problem, sim, candidate, iterations, runner_up, is_mirrored) = chosen;

    // Polish the winner on all points, one-way (without it the subsample left 2.8 mm on one
    // test mug).
    let polish = Schedule {
        fwd: &all,
        rev: 0,
        iterations: params.max_iterations,
        approx: false,
    };
    let polished = problem.icp(sim, &polish, b);
    let (rmse_m, fitness, score_m) = problem.evaluate(&polished.sim, &rank, b);
    if !(rmse_m.is_finite() && score_m.is_finite()) {
        return Err(TransferError::Diverged { candidate });
    }

    Ok(Alignment {
        object_from_annotation: polished.sim.to_similarity(),
        mirrored: is_mirrored,
        rmse_m,
        fitness,
        candidate,
        iterations: iterations + polished.iterations,
        score_rmse_m: score_m,
        runner_up_score_rmse_m: runner_up,
    })
}

/// The reflection of the mirrored candidates: `x -> -x` (any one reflection will do: the 24
/// rotations after it reach all 24 improper axis maps).
fn mirror(p: [f64; 3]) -> [f64; 3] {
    [-p[0], p[1], p[2]]
}

/// The bounding box of the mirrored points.
fn points_bbox_of_mirror(b: &Aabb3) -> Aabb3 {
    Aabb3 {
        min: [-b.max[0], b.min[1], b.min[2]],
        max: [-b.min[0], b.max[1], b.max[2]],
    }
}

/// The bounding boxes of the mesh (referenced vertices) and of the annotation points, each
/// checked to have a usable extent; too many points for `u32` indices is an error too.
fn checked_extents(
    mesh: &Mesh,
    points_in_annotation: &[[f64; 3]],
) -> Result<(Aabb3, Aabb3), TransferError> {
    let mesh_bbox = referenced_bbox(mesh);
    check_extent("mesh", &mesh_bbox)?;
    let points_bbox = points_bbox("annotation points", points_in_annotation)?;
    check_extent("annotation points", &points_bbox)?;
    if points_in_annotation.len() > u32::MAX as usize {
        return Err(TransferError::InvalidParams {
            field: "points_in_annotation",
            reason: "more than u32::MAX points".into(),
        });
    }
    Ok((mesh_bbox, points_bbox))
}

/// One refined hypothesis, ranked on all points.
struct Refined {
    /// Index of its axis-permutation candidate.
    candidate: usize,
    /// The refined pose.
    sim: Sim,
    /// Refinement iterations.
    iterations: usize,
    /// Fitness of the pose on all points.
    fitness: f64,
    /// Symmetric ranking score of the pose, metres.
    score_m: f64,
}

impl MeshSide {
    /// Area-weighted surface samples of `mesh`, drawn from `samples_key`'s stream.
    fn new(
        mesh: &Mesh,
        mesh_bbox: &Aabb3,
        params: &TransferParams,
        samples_key: SeedKey<'_>,
    ) -> Result<Self, TransferError> {
        let sampler = SurfaceSampler::new(mesh);
        if sampler.is_empty() {
            return Err(TransferError::Degenerate {
                what: "mesh surface (zero area)",
                extents: mesh_bbox.extents(),
            });
        }
        let mut rng = samples_key.rng();
        let mut samples = Vec::new();
        sampler.sample_into(&mut rng, params.mesh_samples, &mut samples);
        let points: Vec<Vector3<f64>> = samples.iter().map(|s| s.point.coords).collect();
        let faces: Vec<u32> = samples.iter().map(|s| s.face).collect();
        let f32s: Vec<[f32; 3]> = points.iter().map(to_f32).collect();
        Ok(Self {
            tree: build_tree("mesh samples", &f32s)?,
            samples: points,
            sample_faces: faces,
        })
    }
}

impl<'a> Problem<'a> {
    /// The fixed data of one object's alignment for one handedness of its annotation: the
    /// shared ICP target, the points' k-d tree and the thresholds scaled by the mesh diagonal.
    fn new(
        mesh: &'a Mesh,
        side: &'a MeshSide,
        mesh_bbox: &Aabb3,
        points_in_annotation: &[[f64; 3]],
        points_bbox: Aabb3,
        params: &TransferParams,
    ) -> Result<Self, TransferError> {
        let diag_m = mesh_bbox.diagonal();
        let points: Vec<Vector3<f64>> = points_in_annotation
            .iter()
            .map(|p| Vector3::new(p[0], p[1], p[2]))
            .collect();
        let points_f32: Vec<[f32; 3]> = points.iter().map(to_f32).collect();
        let inlier_m = params.inlier_distance_ratio * diag_m;
        Ok(Problem {
            mesh,
            side,
            points,
            points_tree: build_tree("annotation points", &points_f32)?,
            points_bbox,
            inlier_m,
            cap2: (SCORE_CAP_INLIERS * inlier_m).powi(2),
            outlier_factor: params.outlier_factor,
            refine_scale: params.refine_scale,
            tol_m: params.convergence_tolerance * diag_m,
        })
    }
}

impl Problem<'_> {
    /// The coarse stage: every axis candidate, its initial scale from the diagonals
    /// (rotation-invariant) and the centres matched, ICP on the coarse subset; best first.
    fn coarse(
        &self,
        coarse_idx: &[u32],
        mesh_bbox: &Aabb3,
        params: &TransferParams,
        b: &mut Buffers,
    ) -> Vec<(usize, Run)> {
        let diag_m = mesh_bbox.diagonal();
        let points_bbox = &self.points_bbox;
        let coarse_sched = |iterations| Schedule {
            fwd: coarse_idx,
            rev: coarse_idx.len(),
            iterations,
            approx: true,
        };
        let first = coarse_sched(params.coarse_iterations.min(COARSE_PRUNE_AFTER));
        let s0 = diag_m / points_bbox.diagonal();
        let c_mesh = Vector3::from(mesh_bbox.center());
        let c_pts = Vector3::from(points_bbox.center());
        let mut coarse: Vec<(usize, Run)> = axis_rotations()
            .iter()
            .enumerate()
            .map(|(ci, rot)| {
                let init = Sim {
                    s: s0,
                    r: *rot,
                    t: c_mesh - rot * c_pts * s0,
                };
                (ci, self.icp(init, &first, b))
            })
            .collect();
        // Successive halving: after a couple of iterations the hopeless candidates are obvious;
        // only the best few get the rest of the coarse iterations.
        let by_score = |a: &(usize, Run), c: &(usize, Run)| {
            a.1.score_m.total_cmp(&c.1.score_m).then(a.0.cmp(&c.0))
        };
        coarse.sort_by(by_score);
        coarse.truncate(COARSE_SURVIVORS.max(params.refine_candidates));
        let rest = coarse_sched(params.coarse_iterations.saturating_sub(COARSE_PRUNE_AFTER));
        if rest.iterations > 0 {
            for (_, run) in &mut coarse {
                let more = self.icp(run.sim, &rest, b);
                *run = Run {
                    iterations: run.iterations + more.iterations,
                    ..more
                };
            }
            coarse.sort_by(by_score);
        }
        coarse
    }

    /// Up to `max` of the best *distinct* coarse poses (`coarse` sorted best first): on
    /// near-symmetric objects several candidates fall into the same basin, and refining
    /// duplicates would crowd out the real alternatives. Candidates far behind the best are
    /// not worth a refinement.
    fn distinct(&self, coarse: Vec<(usize, Run)>, max: usize, same_m: f64) -> Vec<(usize, Run)> {
        let keep_below = coarse.first().map_or(f64::INFINITY, |c| c.1.score_m) * COARSE_KEEP_RATIO;
        let mut picked: Vec<(usize, Run)> = Vec::with_capacity(max);
        for (ci, run) in coarse {
            if picked.len() == max || run.score_m > keep_below {
                break;
            }
            if picked
                .iter()
                .all(|(_, p)| p.sim.max_corner_shift(&run.sim, &self.points_bbox) >= same_m)
            {
                picked.push((ci, run));
            }
        }
        picked
    }

    /// Refines each picked pose on the refine subset (one-way, exact queries) and scores it on
    /// all points with the symmetric `rank` schedule.
    ///
    /// One-way because near a basin's optimum the reverse pairs (mesh sample to the nearest of
    /// the discrete, noisy annotation points) bias the pose: measured 0.2-0.4 mm on the test
    /// objects against below 0.15 mm one-way, whose closest-point-on-face targets are unbiased;
    /// and it needs fewer iterations. A wrong candidate that shrinks meanwhile still loses the
    /// ranking, whose reverse half it fails.
    fn refine(
        &self,
        picked: Vec<(usize, Run)>,
        refine_idx: &[u32],
        rank: &Schedule,
        params: &TransferParams,
        b: &mut Buffers,
    ) -> Result<Vec<Refined>, TransferError> {
        let refine = Schedule {
            fwd: refine_idx,
            rev: 0,
            iterations: params.max_iterations,
            approx: false,
        };
        let mut refined: Vec<Refined> = Vec::with_capacity(picked.len());
        for (candidate, run) in picked {
            let fine = self.icp(run.sim, &refine, b);
            let (_, fitness, score_m) = self.evaluate(&fine.sim, rank, b);
            if !score_m.is_finite() {
                return Err(TransferError::Diverged { candidate });
            }
            refined.push(Refined {
                candidate,
                sim: fine.sim,
                iterations: fine.iterations,
                fitness,
                score_m,
            });
        }
        Ok(refined)
    }

    /// The winner among the refined hypotheses (best fitness within the tie band of the best
    /// score, then score, then candidate index) and the best score of a different pose.
    fn winner<'r>(
        &self,
        refined: &'r [Refined],
        same_m: f64,
    ) -> Result<(&'r Refined, Option<f64>), TransferError> {
        let best_score = refined
            .iter()
            .map(|x| x.score_m)
            .fold(f64::INFINITY, f64::min);
        let band = best_score * (1.0 + SCORE_TIE_RATIO);
        let winner = refined
            .iter()
            .filter(|x| x.score_m <= band)
            .min_by(|a, c| {
                c.fitness
                    .total_cmp(&a.fitness)
                    .then(a.score_m.total_cmp(&c.score_m))
                    .then(a.candidate.cmp(&c.candidate))
            })
            .ok_or(TransferError::Diverged { candidate: 0 })?;
        let runner_up = refined
            .iter()
            .filter(|x| x.sim.max_corner_shift(&winner.sim, &self.points_bbox) >= same_m)
            .map(|x| x.score_m)
            .min_by(f64::total_cmp);
        Ok((winner, runner_up))
    }
}

/// The 24 candidate rotations `object_from_annotation` tries, in candidate-index order.
pub fn candidate_rotations() -> Vec<Matrix3<f64>> {
    axis_rotations()
}
