//! Farthest point sampling and ball query for the PointNet++ encoder of a crop.
//!
//! Same semantics as the reference PointNet++ kernels (and `langshape-grounding`'s sampling):
//! FPS starts at point 0 and takes the farthest point, lowest index on ties; a ball takes the
//! first `nsample` points in index order within the radius and repeats its first to fill.
//! Kept here rather than imported because stage crates do not depend on each other
//! (ARCHITECTURE.md); a crop has a few hundred points, so these plain loops cost microseconds.

#[inline]
fn dist_sq(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    let (dx, dy, dz) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    dx * dx + dy * dy + dz * dz
}

/// Indices of `count` farthest-point samples of `points` (`count <= points.len()`, checked by
/// the caller's config validation; a shorter list is returned otherwise).
pub fn farthest_point_sample(points: &[[f32; 3]], count: usize) -> Vec<u32> {
    let n = points.len();
    let count = count.min(n);
    let mut out = Vec::with_capacity(count);
    if count == 0 {
        return out;
    }
    let mut min_d = vec![f32::INFINITY; n];
    let mut last = 0usize;
    out.push(0);
    while out.len() < count {
        let chosen = points[last];
        let (mut best, mut best_d) = (0usize, -1.0f32);
        for (i, (p, d)) in points.iter().zip(min_d.iter_mut()).enumerate() {
            let nd = dist_sq(p, &chosen);
            if nd < *d {
                *d = nd;
            }
            if *d > best_d {
                best_d = *d;
                best = i;
            }
        }
        last = best;
        out.push(best as u32);
    }
    out
}

/// Per centre, `nsample` indices of `points` within `radius` (first in index order, padded
/// with the first found; a centre with none, impossible when centres are points, gets 0s).
pub fn ball_query(
    points: &[[f32; 3]],
    centres: &[[f32; 3]],
    radius: f32,
    nsample: usize,
) -> Vec<u32> {
    let r2 = radius * radius;
    let mut out = Vec::with_capacity(centres.len() * nsample);
    for c in centres {
        let start = out.len();
        for (i, p) in points.iter().enumerate() {
            if dist_sq(p, c) < r2 {
                out.push(i as u32);
                if out.len() - start == nsample {
                    break;
                }
            }
        }
        let first = out.get(start).copied().unwrap_or(0);
        out.resize(start + nsample, first);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fps_spreads_and_balls_fill() {
        let pts = [
            [0.0, 0.0, 0.0],
            [0.1, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 0.0, 0.0],
        ];
        assert_eq!(farthest_point_sample(&pts, 3), vec![0, 2, 3]);
        assert_eq!(farthest_point_sample(&pts, 9).len(), 4);
        let g = ball_query(&pts, &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], 0.2, 3);
        assert_eq!(g, vec![0, 1, 0, 2, 2, 2]);
    }
}
