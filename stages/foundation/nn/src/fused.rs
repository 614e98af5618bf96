//! Batch norm as fused CPU kernels: the channel statistics, the normalisation and its
//! backward pass each in one or two sweeps over the [M, C] rows.
//!
//! Composed from candle's broadcast operations the same pass took about 1.2 s forward and
//! backward on a [131072, 64] batch (PointNet++'s first grouping level), two and a half times
//! the Linear layer before it, because each broadcast step writes a full-size temporary. The
//! sums run in f64 over fixed row chunks that are added in chunk order, so the result does not
//! depend on the thread count.

use candle_core::{CpuStorage, CustomOp1, CustomOp2, CustomOp3, Layout, Result, Shape, Tensor};
use rayon::prelude::*;

/// Rows per chunk of a parallel sum: fixed, so chunk boundaries (and the sums' rounding) are
/// the same on any machine.
const CHUNK_ROWS: usize = 1024;

fn contiguous<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> Result<&'a [f32]> {
    let data = s.as_slice::<f32>()?;
    match l.contiguous_offsets() {
        Some((start, end)) => Ok(&data[start..end]),
        None => Err(candle_core::Error::Msg(format!(
            "fused batch norm: {what} is not contiguous"
        ))),
    }
}

fn rows_by_channels(l: &Layout) -> Result<(usize, usize)> {
    l.shape().dims2()
}

/// Per-channel sums of `term(row, channel)` over all rows, `K` of them at once.
fn channel_sums<const K: usize>(
    rows: usize,
    channels: usize,
    term: impl Fn(usize, usize) -> [f64; K] + Sync,
) -> Vec<[f64; K]> {
    let partials: Vec<Vec<[f64; K]>> = (0..rows.div_ceil(CHUNK_ROWS))
        .into_par_iter()
        .map(|chunk| {
            let mut acc = vec![[0.0f64; K]; channels];
            for r in chunk * CHUNK_ROWS..((chunk + 1) * CHUNK_ROWS).min(rows) {
                for (j, a) in acc.iter_mut().enumerate() {
                    for (a, t) in a.iter_mut().zip(term(r, j)) {
                        *a += t;
                    }
                }
            }
            acc
        })
        .collect();
    let mut total = vec![[0.0f64; K]; channels];
    for part in partials {
        for (t, p) in total.iter_mut().zip(part) {
            for (t, p) in t.iter_mut().zip(p) {
                *t += p;
            }
        }
    }
    total
}

/// `(x - mean) * scale + shift` per channel over the [M, C] rows of `x`, in f32 in that
/// order (candle's broadcast chain's order, which the inference pass's bytes rely on).
fn scale_rows(x: &[f32], c: usize, mean: &[f32], scale: &[f32], shift: &[f32]) -> Vec<f32> {
    let mut y = vec![0f32; x.len()];
    y.par_chunks_mut(c * CHUNK_ROWS)
        .zip(x.par_chunks(c * CHUNK_ROWS))
        .for_each(|(yc, xc)| {
            for (yr, xr) in yc.chunks_mut(c).zip(xc.chunks(c)) {
                for (j, (y, x)) in yr.iter_mut().zip(xr).enumerate() {
                    *y = (x - mean[j]) * scale[j] + shift[j];
                }
            }
        });
    y
}

/// The batch's per-channel mean and biased variance, as a [2, C] tensor.
pub(crate) struct ChannelStats;

impl CustomOp1 for ChannelStats {
    fn name(&self) -> &'static str {
        "batch-norm-stats"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let (m, c) = rows_by_channels(l)?;
        let x = contiguous(s, l, "the input")?;
        let n = m.max(1) as f64;
        let mean: Vec<f64> = channel_sums(m, c, |r, j| [f64::from(x[r * c + j])])
            .iter()
            .map(|[s]| s / n)
            .collect();
        let var = channel_sums(m, c, |r, j| {
            let d = f64::from(x[r * c + j]) - mean[j];
            [d * d]
        });
        let mut out: Vec<f32> = mean.iter().map(|&v| v as f32).collect();
        out.extend(var.iter().map(|[s]| (s / n) as f32));
        Ok((CpuStorage::F32(out), Shape::from((2, c))))
    }
}

/// `(x - mean) * inv_std * weight + bias` on (x [M, C], weight [C], bias [C]), with batch
/// norm's backward pass through the batch statistics.
pub(crate) struct Normalize {
    pub mean: Vec<f32>,
    pub inv_std: Vec<f32>,
}

impl CustomOp3 for Normalize {
    fn name(&self) -> &'static str {
        "batch-norm-normalize"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (m, c) = rows_by_channels(l1)?;
        let x = contiguous(s1, l1, "the input")?;
        let w = contiguous(s2, l2, "the weight")?;
        let b = contiguous(s3, l3, "the bias")?;
        // Centred first: folding the mean into the shift would cancel badly where the
        // variance is near zero (the scale is then 1 / sqrt(eps)).
        let scale: Vec<f32> = (0..c).map(|j| self.inv_std[j] * w[j]).collect();
        Ok((
            CpuStorage::F32(scale_rows(x, c, &self.mean, &scale, b)),
            Shape::from((m, c)),
        ))
    }

    fn bwd(
        &self,
        x: &Tensor,
        weight: &Tensor,
        _bias: &Tensor,
        _y: &Tensor,
        grad_y: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let grad_y = grad_y.contiguous()?;
        let sums = x.apply_op2_no_bwd(&grad_y, &GradSums(self))?;
        let mut rows = sums.to_vec2::<f32>()?.into_iter();
        let (Some(sum_dy), Some(sum_dy_xhat)) = (rows.next(), rows.next()) else {
            return Err(candle_core::Error::Msg(
                "fused batch norm: the gradient sums lack a row".into(),
            ));
        };
        let grad_x = x.apply_op2_no_bwd(
            &grad_y,
            &GradInput {
                norm: self,
                weight: weight.to_vec1::<f32>()?,
                sum_dy,
                sum_dy_xhat,
            },
        )?;
        let grad_bias = sums.get(0)?;
        let grad_weight = sums.get(1)?;
        Ok((Some(grad_x), Some(grad_weight), Some(grad_bias)))
    }
}

impl Normalize {
    /// The normalised input of channel `j`.
    fn xhat(&self, x: f32, j: usize) -> f32 {
        (x - self.mean[j]) * self.inv_std[j]
    }
}

/// Per channel: the sum of the output gradient and of it times the normalised input, [2, C].
struct GradSums<'a>(&'a Normalize);

impl CustomOp2 for GradSums<'_> {
    fn name(&self) -> &'static str {
        "batch-norm-grad-sums"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (m, c) = rows_by_channels(l1)?;
        let x = contiguous(s1, l1, "the input")?;
        let dy = contiguous(s2, l2, "the output gradient")?;
        let sums = channel_sums(m, c, |r, j| {
            let i = r * c + j;
            [f64::from(dy[i]), f64::from(dy[i] * self.0.xhat(x[i], j))]
        });
        let mut out: Vec<f32> = sums.iter().map(|s| s[0] as f32).collect();
        out.extend(sums.iter().map(|s| s[1] as f32));
        Ok((CpuStorage::F32(out), Shape::from((2, c))))
    }
}

/// The input gradient through the batch statistics:
/// `w * inv_std * (dy - mean(dy) - xhat * mean(dy * xhat))`.
struct GradInput<'a> {
    norm: &'a Normalize,
    weight: Vec<f32>,
    sum_dy: Vec<f32>,
    sum_dy_xhat: Vec<f32>,
}

impl CustomOp2 for GradInput<'_> {
    fn name(&self) -> &'static str {
        "batch-norm-grad-input"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (m, c) = rows_by_channels(l1)?;
        let x = contiguous(s1, l1, "the input")?;
        let dy = contiguous(s2, l2, "the output gradient")?;
        let n = m.max(1) as f32;
        let scale: Vec<f32> = (0..c)
            .map(|j| self.weight[j] * self.norm.inv_std[j])
            .collect();
        let mean_dy: Vec<f32> = self.sum_dy.iter().map(|s| s / n).collect();
        let mean_dy_xhat: Vec<f32> = self.sum_dy_xhat.iter().map(|s| s / n).collect();
        let mut dx = vec![0f32; m * c];
        dx.par_chunks_mut(c * CHUNK_ROWS)
            .zip(x.par_chunks(c * CHUNK_ROWS))
            .zip(dy.par_chunks(c * CHUNK_ROWS))
            .for_each(|((dxc, xc), dyc)| {
                for ((dxr, xr), dyr) in dxc.chunks_mut(c).zip(xc.chunks(c)).zip(dyc.chunks(c)) {
                    for (j, ((dx, x), dy)) in dxr.iter_mut().zip(xr).zip(dyr).enumerate() {
                        let xhat = self.norm.xhat(*x, j);
                        *dx = scale[j] * (dy - mean_dy[j] - xhat * mean_dy_xhat[j]);
                    }
                }
            });
        Ok((CpuStorage::F32(dx), Shape::from((m, c))))
    }
}

/// Inference's `(x - mean) * scale + bias` on (x [M, C], scale [C], bias [C]) with the running
/// mean: one sweep, and the bytes of candle's broadcast operations (the same f32 operations
/// in the same order), so a model scores as before. The statistics are constants to the
/// gradient; the scale's own gradient reaches the weight through candle.
pub(crate) struct RunningNormalize {
    pub mean: Vec<f32>,
}

impl CustomOp3 for RunningNormalize {
    fn name(&self) -> &'static str {
        "batch-norm-running-normalize"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (m, c) = rows_by_channels(l1)?;
        let x = contiguous(s1, l1, "the input")?;
        let scale = contiguous(s2, l2, "the scale")?;
        let b = contiguous(s3, l3, "the bias")?;
        Ok((
            CpuStorage::F32(scale_rows(x, c, &self.mean, scale, b)),
            Shape::from((m, c)),
        ))
    }

    fn bwd(
        &self,
        x: &Tensor,
        scale: &Tensor,
        _bias: &Tensor,
        _y: &Tensor,
        grad_y: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let width = self.mean.len();
        let grad_x = grad_y.broadcast_mul(&scale.reshape((1, width))?)?;
        let mean = Tensor::new(self.mean.as_slice(), x.device())?.reshape((1, width))?;
        let grad_scale = (grad_y * x.broadcast_sub(&mean)?)?.sum(0)?;
        let grad_bias = grad_y.sum(0)?;
        Ok((Some(grad_x), Some(grad_scale), Some(grad_bias)))
    }
}
