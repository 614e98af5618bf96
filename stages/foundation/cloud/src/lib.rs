//! Point-cloud helpers shared by langshape's downstream models: PointNet++ sampling and
//! grouping on the CPU (farthest point sampling, ball query) and the 3-nearest-neighbour
//! inverse-distance weights of feature propagation.
//!
//! The semantics follow the reference CUDA kernels of PointNet++ (Qi et al. 2017) so that a
//! model trained here behaves like one trained there:
//! * FPS starts at point 0 and always takes the point farthest (squared Euclidean) from the
//!   chosen set, the lowest index on a tie;
//! * ball query takes, per centre, the first `nsample` points *in index order* with squared
//!   distance below `radius^2` and repeats the first one to fill the group;
//! * interpolation weights are 1 / (squared distance + eps), normalised over the 3 nearest.
//!
//! Every function writes into caller-owned buffers (`&mut [u32]`, `&mut [f32]`) so a training
//! loop reuses them and the inner loops never allocate. Coordinates are in whatever frame the
//! caller uses (the models use unit-sphere or gripper-scaled clouds).

#![warn(missing_docs)]

/// A call whose buffers or inputs do not fit each other; the message gives the sizes.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ShapeError(pub String);

/// Added to squared distances before inverting them, so a query coinciding with a known point
/// gets a large finite weight instead of infinity (the reference kernel's 1e-8).
pub const INTERPOLATION_EPS_M2: f32 = 1e-8;

#[inline]
fn dist_sq(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    let (dx, dy, dz) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    dx * dx + dy * dy + dz * dz
}

/// Farthest point sampling of `out.len()` indices of `points` into `out`.
/// `scratch_min_dist_sq` (length `points.len()`) holds each point's squared distance to the
/// chosen set.
pub fn farthest_point_sample(
    points: &[[f32; 3]],
    out: &mut [u32],
    scratch_min_dist_sq: &mut [f32],
) -> Result<(), ShapeError> {
    let n = points.len();
    if out.len() > n || n == 0 {
        return Err(ShapeError(format!(
            "farthest point sampling of {} from {} points",
            out.len(),
            n
        )));
    }
    if scratch_min_dist_sq.len() != n {
        return Err(ShapeError(format!(
            "fps scratch has {} entries for {} points",
            scratch_min_dist_sq.len(),
            n
        )));
    }
    if out.is_empty() {
        return Ok(());
    }
    scratch_min_dist_sq.fill(f32::INFINITY);
    let mut last = 0usize;
    out[0] = 0;
    for slot in out.iter_mut().skip(1) {
        let chosen = points[last];
        let (mut best, mut best_d) = (0usize, -1.0f32);
        // One fused pass: update each point's distance to the set with the newest member and
        // track the arg-max, so FPS costs one sweep of the cloud per sample.
        for (i, (p, d)) in points
            .iter()
            .zip(scratch_min_dist_sq.iter_mut())
            .enumerate()
        {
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
        *slot = best as u32;
    }
    Ok(())
}

/// Ball query: for each of `centres`, the first `nsample` indices of `points` (index order)
/// within `radius` (squared distance strictly below `radius^2`), the first repeated to fill.
/// A centre with no point in its ball gets its nearest point repeated (cannot happen when the
/// centres are FPS samples of `points`, which lie in their own ball).
/// `out` has length `centres.len() * nsample`, row-major by centre.
pub fn ball_query(
    points: &[[f32; 3]],
    centres: &[[f32; 3]],
    radius: f32,
    nsample: usize,
    out: &mut [u32],
) -> Result<(), ShapeError> {
    if nsample == 0 || points.is_empty() || out.len() != centres.len() * nsample {
        return Err(ShapeError(format!(
            "ball query: {} centres x {} samples into {} slots over {} points",
            centres.len(),
            nsample,
            out.len(),
            points.len()
        )));
    }
    let r2 = radius * radius;
    for (c, group) in centres.iter().zip(out.chunks_exact_mut(nsample)) {
        let mut found = 0usize;
        for (i, p) in points.iter().enumerate() {
            if dist_sq(p, c) < r2 {
                group[found] = i as u32;
                found += 1;
                if found == nsample {
                    break;
                }
            }
        }
        if found == 0 {
            let mut best = (f32::INFINITY, 0u32);
            for (i, p) in points.iter().enumerate() {
                let d = dist_sq(p, c);
                if d < best.0 {
                    best = (d, i as u32);
                }
            }
            group[0] = best.1;
            found = 1;
        }
        let first = group[0];
        group[found..].fill(first);
    }
    Ok(())
}

/// The 3 nearest `known` points of every `query` point and their normalised inverse squared
/// distance weights (feature propagation). `out_index` and `out_weight` have length
/// `3 * query.len()`; with fewer than 3 known points the nearest is repeated.
pub fn three_nn_weights(
    query: &[[f32; 3]],
    known: &[[f32; 3]],
    out_index: &mut [u32],
    out_weight: &mut [f32],
) -> Result<(), ShapeError> {
    if known.is_empty() || out_index.len() != 3 * query.len() || out_weight.len() != out_index.len()
    {
        return Err(ShapeError(format!(
            "three_nn: {} queries, {} known, {} / {} output slots",
            query.len(),
            known.len(),
            out_index.len(),
            out_weight.len()
        )));
    }
    for ((q, idx), w) in query
        .iter()
        .zip(out_index.chunks_exact_mut(3))
        .zip(out_weight.chunks_exact_mut(3))
    {
        // Sorted top-3 by (distance, index) kept by insertion; strict `<` keeps the lower
        // index first on ties, as the brute-force sort does.
        let mut best = [(f32::INFINITY, u32::MAX); 3];
        for (i, k) in known.iter().enumerate() {
            let d = dist_sq(q, k);
            if d < best[2].0 {
                if d < best[1].0 {
                    best[2] = best[1];
                    if d < best[0].0 {
                        best[1] = best[0];
                        best[0] = (d, i as u32);
                    } else {
                        best[1] = (d, i as u32);
                    }
                } else {
                    best[2] = (d, i as u32);
                }
            }
        }
        for slot in 1..3 {
            if best[slot].1 == u32::MAX {
                best[slot] = best[0];
            }
        }
        let recip = best.map(|(d, _)| 1.0 / (d + INTERPOLATION_EPS_M2));
        let norm: f32 = recip.iter().sum();
        for s in 0..3 {
            idx[s] = best[s].1;
            w[s] = recip[s] / norm;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use langshape_geometry::Rng;

    fn cloud(n: usize, seed: u64) -> Vec<[f32; 3]> {
        let mut rng = Rng::from_u64(seed);
        (0..n)
            .map(|_| {
                [
                    rng.range(-1.0, 1.0) as f32,
                    rng.range(-1.0, 1.0) as f32,
                    rng.range(-1.0, 1.0) as f32,
                ]
            })
            .collect()
    }

    /// FPS by definition: recompute every point's distance to the whole chosen set each step.
    fn fps_brute(points: &[[f32; 3]], m: usize) -> Vec<u32> {
        let mut chosen = vec![0u32];
        while chosen.len() < m {
            let mut best = (0usize, -1.0f32);
            for (i, p) in points.iter().enumerate() {
                let d = chosen
                    .iter()
                    .map(|&c| dist_sq(p, &points[c as usize]))
                    .fold(f32::INFINITY, f32::min);
                if d > best.1 {
                    best = (i, d);
                }
            }
            chosen.push(best.0 as u32);
        }
        chosen
    }

    #[test]
    fn fps_matches_brute_force_and_spreads() {
        let points = cloud(700, 1);
        let mut out = vec![0u32; 64];
        let mut scratch = vec![0f32; points.len()];
        farthest_point_sample(&points, &mut out, &mut scratch).unwrap();
        assert_eq!(out, fps_brute(&points, 64));
        let mut uniq = out.clone();
        uniq.sort_unstable();
        uniq.dedup();
        assert_eq!(
            uniq.len(),
            64,
            "FPS never repeats a point while distinct ones remain"
        );
        // a tiny example by hand: on a line 0, 1, 10, 4 the order is 0, 10, 4 (farthest from
        // {0, 10} is 4 at distance 4 vs 1 at distance 1)
        let line = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [10.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
        ];
        let mut out = [0u32; 3];
        farthest_point_sample(&line, &mut out, &mut [0.0; 4]).unwrap();
        assert_eq!(out, [0, 2, 3]);
        assert!(farthest_point_sample(&line, &mut [0u32; 5], &mut [0.0; 4]).is_err());
    }

    #[test]
    fn ball_query_matches_brute_force() {
        let points = cloud(900, 2);
        let centres: Vec<[f32; 3]> = cloud(40, 3);
        let (radius, k) = (0.3f32, 16usize);
        let mut out = vec![0u32; centres.len() * k];
        ball_query(&points, &centres, radius, k, &mut out).unwrap();
        for (c, group) in centres.iter().zip(out.chunks_exact(k)) {
            let inside: Vec<u32> = (0..points.len() as u32)
                .filter(|&i| dist_sq(&points[i as usize], c) < radius * radius)
                .collect();
            let mut expect: Vec<u32> = inside.iter().copied().take(k).collect();
            if expect.is_empty() {
                let nearest = (0..points.len())
                    .min_by(|&a, &b| dist_sq(&points[a], c).total_cmp(&dist_sq(&points[b], c)))
                    .unwrap() as u32;
                expect.push(nearest);
            }
            while expect.len() < k {
                expect.push(expect[0]);
            }
            assert_eq!(group, expect.as_slice());
        }
        // a centre far away from the cloud falls back to its nearest point
        let far = [[5.0f32, 5.0, 5.0]];
        let mut out = vec![0u32; 4];
        ball_query(&points, &far, 0.1, 4, &mut out).unwrap();
        assert!(out.iter().all(|&i| i == out[0]));
    }

    #[test]
    fn three_nn_matches_brute_force() {
        let known = cloud(300, 4);
        let query = cloud(200, 5);
        let mut idx = vec![0u32; 3 * query.len()];
        let mut w = vec![0f32; 3 * query.len()];
        three_nn_weights(&query, &known, &mut idx, &mut w).unwrap();
        for (qi, q) in query.iter().enumerate() {
            let mut all: Vec<(f32, u32)> = known
                .iter()
                .enumerate()
                .map(|(i, k)| (dist_sq(q, k), i as u32))
                .collect();
            all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let expect_idx: Vec<u32> = all[..3].iter().map(|x| x.1).collect();
            assert_eq!(&idx[3 * qi..3 * qi + 3], expect_idx.as_slice());
            let recip: Vec<f32> = all[..3]
                .iter()
                .map(|x| 1.0 / (x.0 + INTERPOLATION_EPS_M2))
                .collect();
            let norm: f32 = recip.iter().sum();
            for s in 0..3 {
                assert!((w[3 * qi + s] - recip[s] / norm).abs() < 1e-6);
            }
            assert!((w[3 * qi..3 * qi + 3].iter().sum::<f32>() - 1.0).abs() < 1e-5);
        }
        // a query on a known point takes (almost) all the weight there
        let mut idx = [0u32; 3];
        let mut w = [0f32; 3];
        three_nn_weights(&known[7..8], &known, &mut idx, &mut w).unwrap();
        assert_eq!(idx[0], 7);
        assert!(w[0] > 0.999);
        // fewer than 3 known points: the nearest is repeated
        three_nn_weights(&query[..1], &known[..1], &mut idx, &mut w).unwrap();
        assert_eq!(idx, [0, 0, 0]);
    }
}
