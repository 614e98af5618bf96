//! Surface normals of an observed cloud: PCA over each point's k nearest neighbours (the
//! covariance's smallest eigenvector), oriented towards the sensor when its position is known
//! and away from the cloud's centroid otherwise.

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};

/// The k-d tree type over a cloud (items are point indices).
pub(crate) type Tree = ImmutableKdTree<f32, 3>;

/// Builds a k-d tree serially: callers parallelise across clouds, and kiddo would otherwise
/// switch to rayon for large inputs.
pub(crate) fn build_tree(points: &[[f32; 3]]) -> Result<Tree, crate::DetectError> {
    Tree::builder()
        .with_serial_construction()
        .build_from_slice(points)
        .map_err(|e| crate::DetectError::KdTree(e.to_string()))
}

pub(crate) fn p64(p: &[f32; 3]) -> Point3<f64> {
    Point3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

/// Unit normals of `points` (same order), from the `k` nearest neighbours of each point
/// (itself included). `viewpoint_m`: the sensor's position in the cloud's frame; normals are
/// flipped to face it (a partial view's surface faces its camera). Without it they face away
/// from the centroid. A degenerate neighbourhood (all neighbours on a line) still yields a
/// unit vector, the eigenvector of the smallest eigenvalue.
pub fn estimate_normals(
    points: &[[f32; 3]],
    k: usize,
    viewpoint_m: Option<[f64; 3]>,
) -> Result<Vec<Vector3<f64>>, crate::DetectError> {
    let tree = build_tree(points)?;
    let facing = match viewpoint_m {
        Some(v) => Facing::Viewpoint(v),
        None => Facing::Centroid,
    };
    Ok(normals_with_tree(points, &tree, k, &facing))
}

/// Which way a normal is flipped.
pub(crate) enum Facing<'a> {
    /// Away from the cloud's centroid.
    Centroid,
    /// Towards one sensor.
    Viewpoint([f64; 3]),
    /// Towards each point's own sensor (a cloud merged from several views).
    PerPoint(&'a [[f64; 3]]),
}

pub(crate) fn normals_with_tree(
    points: &[[f32; 3]],
    tree: &Tree,
    k: usize,
    facing: &Facing<'_>,
) -> Vec<Vector3<f64>> {
    let n = points.len().max(1);
    let centroid = points
        .iter()
        .fold(Vector3::zeros(), |a, p| a + p64(p).coords)
        / n as f64;
    let k = NonZeroUsize::new(k.clamp(1, points.len().max(1))).unwrap_or(NonZeroUsize::MIN);
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let found = tree
                .query(p)
                .nearest_n::<SquaredEuclidean<f32>>(k)
                .execute();
            let q: Vec<Vector3<f64>> = found
                .iter()
                .map(|r| p64(&points[r.item as usize]).coords)
                .collect();
            let mean = q.iter().fold(Vector3::zeros(), |a, v| a + v) / q.len().max(1) as f64;
            let mut cov = Matrix3::zeros();
            for v in &q {
                let d = v - mean;
                cov += d * d.transpose();
            }
            let eig = SymmetricEigen::new(cov);
            let mut best = 0;
            for i in 1..3 {
                if eig.eigenvalues[i] < eig.eigenvalues[best] {
                    best = i;
                }
            }
            let mut nrm: Vector3<f64> = eig.eigenvectors.column(best).into_owned();
            let len = nrm.norm();
            nrm = if len > 0.0 && len.is_finite() {
                nrm / len
            } else {
                Vector3::z()
            };
            let at = p64(p).coords;
            let towards = match facing {
                Facing::Viewpoint(v) => Vector3::new(v[0], v[1], v[2]) - at,
                Facing::PerPoint(v) => v.get(i).map_or(at - centroid, |v| Vector3::from(*v) - at),
                Facing::Centroid => at - centroid,
            };
            if nrm.dot(&towards) < 0.0 {
                nrm = -nrm;
            }
            nrm
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plane_gets_its_normal_facing_the_viewpoint() {
        let mut pts = Vec::new();
        for i in 0..20 {
            for j in 0..20 {
                pts.push([i as f32 * 0.002, j as f32 * 0.002, 0.01]);
            }
        }
        let up = estimate_normals(&pts, 12, Some([0.0, 0.0, 1.0])).unwrap();
        assert!(up.iter().all(|n| (n.z - 1.0).abs() < 1e-6), "{:?}", up[0]);
        let down = estimate_normals(&pts, 12, Some([0.0, 0.0, -1.0])).unwrap();
        assert!(down.iter().all(|n| (n.z + 1.0).abs() < 1e-6));
    }
}
