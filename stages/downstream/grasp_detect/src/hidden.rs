//! The space one view hides: each observed point, seen from its sensor, shadows a thin
//! slab right behind it, where the unobserved rest of the object most likely is. A hand
//! whose boxes reach into that slab would start inside the object's hidden side.

use langshape_geometry::Pose;
use langshape_geometry::gripper::GripperBox;
use nalgebra::{Point3, Vector3};

use crate::normals::{Tree, p64};

/// Sample spacing inside a gripper box (metres): finer than a finger's thickness (10 mm),
/// so each box has at least two samples across.
const BOX_STEP_M: f64 = 0.004;

/// Grid cells at most; a view whose points spread wider gets coarser cells (each query
/// scans its cell's neighbours, so the answer does not change, only the cost).
const MAX_CELLS: usize = 1 << 20;

/// The points of one view in its sensor's image plane (tangent coordinates u = right / z,
/// v = up / z, z the depth along the view axis), binned in a grid whose cell is at least one
/// point's splat radius wide, so a query scans its own and the 8 neighbouring cells.
pub(crate) struct ViewShadow {
    eye: Point3<f64>,
    right: Vector3<f64>,
    up: Vector3<f64>,
    forward: Vector3<f64>,
    /// The radius (metres) of the disc each point stands for: the cloud's median spacing.
    splat_m: f64,
    cell: f64,
    u0: f64,
    v0: f64,
    cols: usize,
    rows: usize,
    /// Cell `c` holds `entries[starts[c]..starts[c + 1]]`: (u, v, z) of its points.
    starts: Vec<u32>,
    entries: Vec<[f64; 3]>,
}

impl ViewShadow {
    /// `None` for a cloud with no point in front of the sensor.
    pub(crate) fn new(
        points: &[[f32; 3]],
        tree: &Tree,
        eye: Point3<f64>,
        centroid: Point3<f64>,
    ) -> Option<Self> {
        let forward = (centroid - eye).try_normalize(1e-12)?;
        let right = langshape_geometry::directions::perpendicular(&forward);
        let up = forward.cross(&right);
        let uvz: Vec<[f64; 3]> = points
            .iter()
            .filter_map(|p| {
                let d = p64(p) - eye;
                let z = d.dot(&forward);
                (z > 1e-6).then(|| [d.dot(&right) / z, d.dot(&up) / z, z])
            })
            .collect();
        let z_min = uvz.iter().map(|e| e[2]).fold(f64::INFINITY, f64::min);
        let splat_m = median_spacing(points, tree)?;
        if !z_min.is_finite() || splat_m <= 0.0 {
            return None;
        }
        let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for e in &uvz {
            u0 = u0.min(e[0]);
            v0 = v0.min(e[1]);
            u1 = u1.max(e[0]);
            v1 = v1.max(e[1]);
        }
        // The nearest point has the widest splat in tangent units.
        let mut cell = splat_m / z_min;
        let (mut cols, mut rows);
        loop {
            cols = ((u1 - u0) / cell).floor() as usize + 1;
            rows = ((v1 - v0) / cell).floor() as usize + 1;
            if cols.saturating_mul(rows) <= MAX_CELLS {
                break;
            }
            cell *= 2.0;
        }
        let index = |e: &[f64; 3]| -> usize {
            let c = (((e[0] - u0) / cell) as usize).min(cols - 1);
            let r = (((e[1] - v0) / cell) as usize).min(rows - 1);
            r * cols + c
        };
        let mut starts = vec![0u32; cols * rows + 1];
        for e in &uvz {
            starts[index(e) + 1] += 1;
        }
        for c in 0..cols * rows {
            starts[c + 1] += starts[c];
        }
        let mut fill: Vec<u32> = starts[..cols * rows].to_vec();
        let mut entries = vec![[0.0; 3]; uvz.len()];
        for e in &uvz {
            let c = index(e);
            entries[fill[c] as usize] = *e;
            fill[c] += 1;
        }
        Some(Self {
            eye,
            right,
            up,
            forward,
            splat_m,
            cell,
            u0,
            v0,
            cols,
            rows,
            starts,
            entries,
        })
    }

    /// Whether `q` lies behind an observed point's disc by more than `margin_m` and less
    /// than `depth_m` along the view axis.
    pub(crate) fn hides(&self, q: &Point3<f64>, margin_m: f64, depth_m: f64) -> bool {
        let d = q - self.eye;
        let z = d.dot(&self.forward);
        if z <= 1e-6 {
            return false;
        }
        let u = d.dot(&self.right) / z;
        let v = d.dot(&self.up) / z;
        let cu = ((u - self.u0) / self.cell).floor();
        let cv = ((v - self.v0) / self.cell).floor();
        if cu < -1.0 || cv < -1.0 || cu > self.cols as f64 || cv > self.rows as f64 {
            return false;
        }
        let (cu, cv) = (cu as i64, cv as i64);
        for r in (cv - 1).max(0)..=(cv + 1).min(self.rows as i64 - 1) {
            for c in (cu - 1).max(0)..=(cu + 1).min(self.cols as i64 - 1) {
                let cell = r as usize * self.cols + c as usize;
                let span = self.starts[cell] as usize..self.starts[cell + 1] as usize;
                for e in &self.entries[span] {
                    let behind = z - e[2];
                    if behind <= margin_m || behind >= depth_m {
                        continue;
                    }
                    let radius = self.splat_m / e[2];
                    let (du, dv) = (u - e[0], v - e[1]);
                    if du * du + dv * dv <= radius * radius {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// Whether any sample of the boxes at `cloud_from_grasp` is hidden ([`Self::hides`]).
    pub(crate) fn hides_hand(
        &self,
        cloud_from_grasp: &Pose,
        boxes: &[GripperBox],
        margin_m: f64,
        depth_m: f64,
    ) -> bool {
        boxes.iter().any(|b| {
            let cloud_from_box = cloud_from_grasp * b.grasp_from_box;
            let h = b.half_extents_m;
            let n = h.map(|e| ((2.0 * e / BOX_STEP_M).ceil() as usize).max(1));
            let at = |k: usize, i: usize| -h[k] + 2.0 * h[k] * i as f64 / n[k] as f64;
            (0..=n[0]).any(|i| {
                (0..=n[1]).any(|j| {
                    (0..=n[2]).any(|k| {
                        let q = cloud_from_box * Point3::new(at(0, i), at(1, j), at(2, k));
                        self.hides(&q, margin_m, depth_m)
                    })
                })
            })
        })
    }
}

/// The median distance from a point to its nearest neighbour, over every 8th point.
fn median_spacing(points: &[[f32; 3]], tree: &Tree) -> Option<f64> {
    use kiddo::SquaredEuclidean;
    let k = std::num::NonZeroUsize::new(2)?;
    let mut d: Vec<f64> = points
        .iter()
        .step_by(8)
        .filter_map(|p| {
            let found = tree
                .query(p)
                .nearest_n::<SquaredEuclidean<f32>>(k)
                .execute();
            found.get(1).map(|r| (r.distance as f64).sqrt())
        })
        .collect();
    if d.is_empty() {
        return None;
    }
    d.sort_by(f64::total_cmp);
    Some(d[d.len() / 2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::normals::build_tree;

    /// A 10 cm square plate at z = 0 (2 mm grid), seen from 0.5 m above.
    fn plate() -> Vec<[f32; 3]> {
        let mut pts = Vec::new();
        for i in 0..=50 {
            for j in 0..=50 {
                pts.push([-0.05 + i as f32 * 0.002, -0.05 + j as f32 * 0.002, 0.0]);
            }
        }
        pts
    }

    #[test]
    fn a_point_just_behind_the_plate_is_hidden_and_one_beside_or_in_front_is_not() {
        let pts = plate();
        let tree = build_tree(&pts).unwrap();
        let eye = Point3::new(0.0, 0.0, 0.5);
        let s = ViewShadow::new(&pts, &tree, eye, Point3::origin()).unwrap();
        assert!((s.splat_m - 0.002).abs() < 1e-6, "{}", s.splat_m);
        let hidden = |x: f64, y: f64, z: f64| s.hides(&Point3::new(x, y, z), 0.003, 0.02);
        assert!(hidden(0.01, 0.02, -0.01), "1 cm under the plate");
        assert!(!hidden(0.01, 0.02, -0.03), "deeper than the slab");
        assert!(!hidden(0.01, 0.02, -0.002), "within the surface margin");
        assert!(!hidden(0.01, 0.02, 0.01), "in front of the plate");
        assert!(
            !hidden(0.07, 0.0, -0.01),
            "beside the plate, seen past its edge"
        );
        // Under the edge, but inside the plate's shadow cone from the eye.
        assert!(hidden(0.0495 * 0.51 / 0.5, 0.0, -0.01));
    }

    #[test]
    fn a_finger_box_under_the_plate_is_hidden_and_beside_it_is_not() {
        let pts = plate();
        let tree = build_tree(&pts).unwrap();
        let s = ViewShadow::new(&pts, &tree, Point3::new(0.0, 0.0, 0.5), Point3::origin()).unwrap();
        let gripper = langshape_geometry::gripper::GripperConfig::default();
        let finger = &gripper.boxes(0.04)[..1];
        let at = |x: f64| {
            Pose::from_parts(
                nalgebra::Translation3::new(x, 0.0, -0.012),
                nalgebra::UnitQuaternion::identity(),
            )
        };
        assert!(s.hides_hand(&at(0.0), finger, 0.003, 0.02));
        assert!(!s.hides_hand(&at(0.2), finger, 0.003, 0.02));
    }
}
