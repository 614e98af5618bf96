//! Small geometric kernels of the ICP: closest point on a triangle, the working similarity,
//! weighted Umeyama, the 24 axis-permutation rotations and bounding boxes of inputs.

use langshape_geometry::{Aabb3, Mesh, Similarity};
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::error::TransferError;

/// The similarity `object_from_annotation` as ICP updates it: `p_object = s * R * p + t`.
/// Kept as raw parts in the loop because nalgebra's `Similarity3` panics on a zero scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sim {
    pub s: f64,
    pub r: Matrix3<f64>,
    pub t: Vector3<f64>,
}

impl Sim {
    #[inline]
    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.r * p * self.s + self.t
    }

    /// The inverse map (object to annotation); `s > 0` is an invariant of every `Sim` we keep.
    #[inline]
    pub fn apply_inverse(&self, q: &Vector3<f64>) -> Vector3<f64> {
        self.r.tr_mul(&(q - self.t)) / self.s
    }

    pub fn to_similarity(self) -> Similarity {
        let rot = Rotation3::from_matrix(&self.r);
        Similarity::from_parts(
            Translation3::from(self.t),
            UnitQuaternion::from_rotation_matrix(&rot),
            self.s,
        )
    }

    /// Largest displacement, between `self` and `other`, of the corners of `bbox` (a box in the
    /// annotation frame): a frame-independent, metric step size.
    pub fn max_corner_shift(&self, other: &Sim, bbox: &Aabb3) -> f64 {
        bbox.corners()
            .iter()
            .map(|c| {
                let p = Vector3::new(c[0], c[1], c[2]);
                (self.apply(&p) - other.apply(&p)).norm()
            })
            .fold(0.0, f64::max)
    }
}

/// Running sums of weighted point pairs for the Umeyama fit; fixed-size so an ICP iteration
/// allocates nothing.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PairSums {
    n: f64,
    sum_src: Vector3<f64>,
    sum_dst: Vector3<f64>,
}

impl PairSums {
    pub fn new() -> Self {
        Self {
            n: 0.0,
            sum_src: Vector3::zeros(),
            sum_dst: Vector3::zeros(),
        }
    }

    #[inline]
    pub fn add(&mut self, src: &Vector3<f64>, dst: &Vector3<f64>) {
        self.n += 1.0;
        self.sum_src += src;
        self.sum_dst += dst;
    }

    pub fn count(&self) -> f64 {
        self.n
    }

    pub fn means(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.sum_src / self.n, self.sum_dst / self.n)
    }
}

/// Second pass of Umeyama: centred cross-covariance and source variance.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Covariance {
    pub cov: Matrix3<f64>,
    pub var_src: f64,
}

impl Covariance {
    pub fn new() -> Self {
        Self {
            cov: Matrix3::zeros(),
            var_src: 0.0,
        }
    }

    #[inline]
    pub fn add(&mut self, src_c: &Vector3<f64>, dst_c: &Vector3<f64>) {
        self.cov += dst_c * src_c.transpose();
        self.var_src += src_c.norm_squared();
    }
}

/// Umeyama (1991): the similarity minimising `sum |dst - (s R src + t)|^2` given the means and
/// centred sums. With `fixed_scale` the rotation is the same (it does not depend on the scale)
/// and only the translation uses the given scale. `None` for degenerate sets (all sources at
/// one point, or a fit that would reflect or collapse).
pub(crate) fn umeyama(
    mean_src: &Vector3<f64>,
    mean_dst: &Vector3<f64>,
    c: &Covariance,
    fixed_scale: Option<f64>,
) -> Option<Sim> {
    if !c.var_src.is_finite() || c.var_src <= 0.0 || !c.cov.iter().all(|v| v.is_finite()) {
        return None;
    }
    let svd = c.cov.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    // Force a proper rotation: flip the weakest axis when the best orthogonal map reflects.
    let d = if (u.determinant() * v_t.determinant()) < 0.0 {
        -1.0
    } else {
        1.0
    };
    let sign = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d));
    let r = u * sign * v_t;
    let sv = svd.singular_values;
    let s = match fixed_scale {
        Some(s) => s,
        None => (sv[0] + sv[1] + d * sv[2]) / c.var_src,
    };
    if !(s.is_finite() && s > 0.0) {
        return None;
    }
    let t = mean_dst - r * mean_src * s;
    if !t.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(Sim { s, r, t })
}

/// The 24 proper axis-aligned rotations (signed permutation matrices with det +1), the
/// identity first, in a fixed order so candidate indices are stable.
pub(crate) fn axis_rotations() -> Vec<Matrix3<f64>> {
    const PERMS: [[usize; 3]; 6] = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let mut out = Vec::with_capacity(24);
    for perm in PERMS {
        for signs in 0..8u32 {
            let mut m = Matrix3::zeros();
            for (row, &col) in perm.iter().enumerate() {
                m[(row, col)] = if signs >> row & 1 == 0 { 1.0 } else { -1.0 };
            }
            if m.determinant() > 0.0 {
                out.push(m);
            }
        }
    }
    out
}

/// Closest point to `p` on triangle `abc` (Ericson, Real-Time Collision Detection 5.1.5);
/// `None` only for numerically degenerate triangles.
#[inline]
pub(crate) fn closest_point_on_triangle(
    p: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return Some(*a);
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return Some(*b);
    }
    let vc = d1 * d4 - d3 * d2;
    let out = if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        a + ab * (d1 / (d1 - d3))
    } else {
        let cp = p - c;
        let d5 = ab.dot(&cp);
        let d6 = ac.dot(&cp);
        if d6 >= 0.0 && d5 <= d6 {
            return Some(*c);
        }
        let vb = d5 * d2 - d1 * d6;
        if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
            a + ac * (d2 / (d2 - d6))
        } else {
            let va = d3 * d6 - d5 * d4;
            if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
                b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))
            } else {
                let denom = 1.0 / (va + vb + vc);
                a + ab * (vb * denom) + ac * (vc * denom)
            }
        }
    };
    out.iter().all(|v| v.is_finite()).then_some(out)
}

#[inline]
pub(crate) fn vertex(mesh: &Mesh, i: u32) -> Vector3<f64> {
    let v = mesh.vertices[i as usize];
    Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64)
}

/// Bounding box of the vertices that triangles use: ShapeNet OBJs can carry unreferenced
/// vertices, which must not move the initial scale and centre.
pub fn referenced_bbox(mesh: &Mesh) -> Aabb3 {
    let mut b = Aabb3::empty();
    for t in &mesh.triangles {
        for &i in t {
            if let Some(v) = mesh.vertices.get(i as usize) {
                b.grow([v[0] as f64, v[1] as f64, v[2] as f64]);
            }
        }
    }
    b
}

/// Bounding-box diagonal of the mesh (referenced vertices), metres: the length that every
/// relative distance in [`crate::TransferParams`] multiplies.
pub fn bbox_diagonal_m(mesh: &Mesh) -> f64 {
    referenced_bbox(mesh).diagonal()
}

/// Validates a point set (non-empty, finite) and returns its bounding box.
pub(crate) fn points_bbox(what: &'static str, points: &[[f64; 3]]) -> Result<Aabb3, TransferError> {
    if points.is_empty() {
        return Err(TransferError::Empty { what });
    }
    if let Some(index) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(TransferError::NonFinite { what, index });
    }
    Ok(Aabb3::from_points(points.iter().copied()))
}

/// Rejects boxes with a zero diagonal or with two vanishing axes (collinear data leaves the
/// rotation about the line undetermined). One flat axis is fine: flat objects exist.
pub(crate) fn check_extent(what: &'static str, b: &Aabb3) -> Result<(), TransferError> {
    let e = b.extents();
    let diag = b.diagonal();
    // Inputs are finite here (checked by the caller), so `<=` also covers a zero diagonal.
    let flat = e.iter().filter(|&&x| x <= 1e-9 * diag).count();
    if !(diag.is_finite() && diag > 0.0) || flat >= 2 {
        return Err(TransferError::Degenerate { what, extents: e });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use langshape_geometry::Rng;

    #[test]
    fn twenty_four_distinct_proper_rotations() {
        let rs = axis_rotations();
        assert_eq!(rs.len(), 24);
        assert_eq!(rs[0], Matrix3::identity());
        for (i, a) in rs.iter().enumerate() {
            assert!((a.determinant() - 1.0).abs() < 1e-12);
            assert!((a * a.transpose() - Matrix3::identity()).norm() < 1e-12);
            for b in &rs[i + 1..] {
                assert!((a - b).norm() > 0.5);
            }
        }
    }

    #[test]
    fn closest_point_matches_brute_force() {
        let mut rng = Rng::from_u64(11);
        let mut v = || {
            Vector3::new(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            )
        };
        for _ in 0..200 {
            let (a, b, c, p) = (v(), v(), v(), v());
            let q = closest_point_on_triangle(&p, &a, &b, &c).unwrap();
            let mut best = f64::INFINITY;
            let n = 300;
            for i in 0..=n {
                for j in 0..=(n - i) {
                    let (u, w) = (i as f64 / n as f64, j as f64 / n as f64);
                    let x = a + (b - a) * u + (c - a) * w;
                    best = best.min((x - p).norm());
                }
            }
            let d = (q - p).norm();
            assert!(d <= best + 1e-9, "{d} > {best}");
            assert!(d >= best - 0.02, "{d} << {best}");
        }
    }

    #[test]
    fn umeyama_recovers_exact_similarity() {
        let mut rng = Rng::from_u64(5);
        let truth = Sim {
            s: 0.137,
            r: *Rotation3::from_euler_angles(0.4, -1.1, 2.5).matrix(),
            t: Vector3::new(0.3, -0.2, 0.05),
        };
        let src: Vec<Vector3<f64>> = (0..50)
            .map(|_| Vector3::new(rng.normal(), rng.normal(), rng.normal()))
            .collect();
        let dst: Vec<Vector3<f64>> = src.iter().map(|p| truth.apply(p)).collect();
        let mut sums = PairSums::new();
        for (a, b) in src.iter().zip(&dst) {
            sums.add(a, b);
        }
        let (ms, md) = sums.means();
        let mut c = Covariance::new();
        for (a, b) in src.iter().zip(&dst) {
            c.add(&(a - ms), &(b - md));
        }
        let got = umeyama(&ms, &md, &c, None).unwrap();
        assert!((got.s - truth.s).abs() < 1e-12);
        assert!((got.r - truth.r).norm() < 1e-10);
        assert!((got.t - truth.t).norm() < 1e-12);
        let fixed = umeyama(&ms, &md, &c, Some(0.2)).unwrap();
        assert_eq!(fixed.s, 0.2);
        assert!((fixed.r - truth.r).norm() < 1e-10);
        // Degenerate: every source at one point.
        let mut c0 = Covariance::new();
        c0.add(&Vector3::zeros(), &Vector3::x());
        assert!(umeyama(&ms, &md, &c0, None).is_none());
    }

    #[test]
    fn extent_checks() {
        let line = Aabb3 {
            min: [0.0; 3],
            max: [1.0, 0.0, 0.0],
        };
        assert!(check_extent("x", &line).is_err());
        let flat = Aabb3 {
            min: [0.0; 3],
            max: [1.0, 1.0, 0.0],
        };
        assert!(check_extent("x", &flat).is_ok());
        assert!(check_extent("x", &Aabb3::from_points([[1.0, 2.0, 3.0]])).is_err());
    }
}
