//! Network layers shared by the grounding model and the grasp scorer (both PointNet++-style
//! encoders on candle): batch norm with running statistics, which candle-nn's own lacks in a
//! form whose statistics a `VarMap` checkpoint saves, and Adam with its moments as named
//! tensors, which candle-nn's `AdamW` keeps private (so a resumed training would restart them).
//!
//! Tensors in, tensors out; the seeded initialiser of both models ([`init`]; batch norm's
//! constant start draws nothing from it, so a seed gives the same Linear weights with or
//! without it); the one place with files is [`files`], the step-file scheme of both models'
//! checkpoint folders.

#![warn(missing_docs)]

mod adam;
pub mod files;
mod fused;
pub mod init;
pub use adam::{Adam, AdamError, AdamParams};
pub use init::seeded_init;

use candle_core::{DType, Result, Tensor, Var};
use candle_nn::{Init, VarBuilder};

/// Batch statistics decay into the running ones by this much per training step (PyTorch's
/// default, which PointNet++ and PointNetGPD train with).
pub const BN_MOMENTUM: f64 = 0.1;
/// Added to the variance before its square root (PyTorch's default).
pub const BN_EPS: f64 = 1e-5;

/// Whether a variable belongs to a batch norm built under a `bnI` prefix (as [`Mlp`] names
/// them): seeded initialisers skip those and leave their constant start.
pub fn is_batch_norm_var(name: &str) -> bool {
    name.split('.').any(|segment| {
        segment
            .strip_prefix("bn")
            .is_some_and(|i| !i.is_empty() && i.bytes().all(|b| b.is_ascii_digit()))
    })
}

/// Batch norm over the rows of a [M, C] tensor: training normalises by the batch's mean and
/// (biased) variance and folds them into the running statistics, inference uses those.
#[derive(Debug)]
pub struct BatchNorm {
    weight: Tensor,
    bias: Tensor,
    running_mean: Var,
    running_var: Var,
}

impl BatchNorm {
    /// Scale 1, shift 0, running mean 0 and variance 1, under `vb`'s prefix.
    pub fn new(width: usize, vb: VarBuilder) -> Result<Self> {
        let var = |name: &str, value: f64| -> Result<Var> {
            let t = vb.get_with_hints(width, name, Init::Const(value))?;
            // A VarBuilder over a VarMap hands out the map's own variable, so `set` on it
            // is what a checkpoint saves.
            Var::from_tensor(&t)
        };
        Ok(Self {
            weight: vb.get_with_hints(width, "weight", Init::Const(1.0))?,
            bias: vb.get_with_hints(width, "bias", Init::Const(0.0))?,
            running_mean: var("running_mean", 0.0)?,
            running_var: var("running_var", 1.0)?,
        })
    }

    /// Normalises `x` ([M, C]): by the batch's statistics when `train` (folding them into the
    /// running ones), by the running ones otherwise; fused passes for 2-D f32 on the CPU.
    pub fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        if x.device().is_cpu() && x.dtype() == DType::F32 && x.rank() == 2 {
            let x = x.contiguous()?;
            return if train {
                self.forward_train_fused(&x)
            } else {
                self.forward_eval_fused(&x)
            };
        }
        self.forward_composed(x, train)
    }

    /// Inference on the CPU: the running statistics in one sweep, where candle's operations
    /// write three full-size temporaries; the same bytes as [`Self::forward_composed`].
    fn forward_eval_fused(&self, x: &Tensor) -> Result<Tensor> {
        let op = fused::RunningNormalize {
            mean: self.running_mean.as_tensor().to_vec1::<f32>()?,
        };
        let scale = self.scale(self.running_var.as_detached_tensor())?;
        x.apply_op3(&scale, &self.bias, op)
    }

    /// `weight / sqrt(var + eps)` on a [C] variance: one formula for both inference passes,
    /// whose equal bytes depend on it.
    fn scale(&self, var: Tensor) -> Result<Tensor> {
        self.weight.div(&(var + BN_EPS)?.sqrt()?)
    }

    /// Training on the CPU: [`fused`]'s kernels, the same arithmetic as
    /// [`Self::forward_composed`] in fewer sweeps over the batch.
    fn forward_train_fused(&self, x: &Tensor) -> Result<Tensor> {
        let rows = x.dim(0)?;
        let stats = x.apply_op1_no_bwd(&fused::ChannelStats)?;
        let unbias = if rows > 1 {
            rows as f64 / (rows - 1) as f64
        } else {
            1.0
        };
        self.decay(&stats.get(0)?, &stats.get(1)?, unbias)?;
        let moments = stats.to_vec2::<f32>()?;
        let inv_std = moments[1]
            .iter()
            .map(|&v| 1.0 / (f64::from(v) + BN_EPS).sqrt() as f32)
            .collect();
        let op = fused::Normalize {
            mean: moments[0].clone(),
            inv_std,
        };
        x.apply_op3(&self.weight, &self.bias, op)
    }

    /// Folds a batch's mean and variance (times `unbias`) into the running statistics.
    fn decay(&self, mean: &Tensor, var: &Tensor, unbias: f64) -> Result<()> {
        let decay = |running: &Var, batch: &Tensor, scale: f64| -> Result<()> {
            let batch = (batch.detach().flatten_all()? * (scale * BN_MOMENTUM))?;
            running.set(&((running.as_tensor() * (1.0 - BN_MOMENTUM))? + batch)?)
        };
        decay(&self.running_mean, mean, 1.0)?;
        decay(&self.running_var, var, unbias)
    }

    /// Any device: candle's own operations (also the reference the fused passes are tested
    /// and benchmarked against).
    pub fn forward_composed(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let width = self.weight.dim(0)?;
        let (centred, var) = if train {
            let rows = x.dim(0)?;
            let mean = x.mean_keepdim(0)?;
            let centred = x.broadcast_sub(&mean)?;
            let var = centred.sqr()?.mean_keepdim(0)?;
            // The running variance is the unbiased one (one row has none: keep the biased 0).
            let unbias = if rows > 1 {
                rows as f64 / (rows - 1) as f64
            } else {
                1.0
            };
            self.decay(&mean, &var, unbias)?;
            (centred, var)
        } else {
            let mean = self.running_mean.as_detached_tensor().reshape((1, width))?;
            let var = self.running_var.as_detached_tensor().reshape((1, width))?;
            (x.broadcast_sub(&mean)?, var)
        };
        // The scale on the [1, C] statistics: one full-size product instead of a division
        // and a product.
        let scale = self.scale(var.flatten_all()?)?.reshape((1, width))?;
        centred
            .broadcast_mul(&scale)?
            .broadcast_add(&self.bias.reshape((1, width))?)
    }
}

/// Shared MLP (Linear, optional batch norm, ReLU per layer) on the last dimension of a 2-D
/// tensor; layer `i` is `layerI`, its batch norm `bnI`.
#[derive(Debug)]
pub struct Mlp {
    layers: Vec<(candle_nn::Linear, Option<BatchNorm>)>,
}

impl Mlp {
    /// Layers of `widths` output features after `in_dim` inputs, with or without batch norm, under
    /// `vb`'s prefix.
    pub fn new(in_dim: usize, widths: &[usize], batch_norm: bool, vb: VarBuilder) -> Result<Self> {
        let mut layers = Vec::with_capacity(widths.len());
        let mut d = in_dim;
        for (i, &w) in widths.iter().enumerate() {
            let linear = candle_nn::linear(d, w, vb.pp(format!("layer{i}")))?;
            let bn = if batch_norm {
                Some(BatchNorm::new(w, vb.pp(format!("bn{i}")))?)
            } else {
                None
            };
            layers.push((linear, bn));
            d = w;
        }
        Ok(Self { layers })
    }

    /// `train`: batch norm by the batch's statistics (folding them into the running ones);
    /// otherwise by the running ones, so a row's output does not depend on its batch.
    pub fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        use candle_core::Module;
        let mut x = x.clone();
        for (linear, bn) in &self.layers {
            x = linear.forward(&x)?;
            if let Some(bn) = bn {
                x = bn.forward(&x, train)?;
            }
            x = x.relu()?;
        }
        Ok(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device};
    use candle_nn::VarMap;

    type ChannelFn<'a> = &'a dyn Fn(f32) -> f32;

    /// A CPU batch norm over `c` channels with the named variables set to `f(channel)`.
    fn batch_norm_with(c: usize, values: &[(&str, ChannelFn<'_>)]) -> BatchNorm {
        let dev = Device::Cpu;
        let varmap = VarMap::new();
        let bn = BatchNorm::new(c, VarBuilder::from_varmap(&varmap, DType::F32, &dev)).unwrap();
        for (name, f) in values {
            let v: Vec<f32> = (0..c).map(|j| f(j as f32)).collect();
            varmap.data().lock().unwrap()[*name]
                .set(&Tensor::new(v, &dev).unwrap())
                .unwrap();
        }
        bn
    }

    #[test]
    fn the_fused_training_pass_matches_candles_operations_and_their_gradients() {
        let dev = Device::Cpu;
        let c = 5;
        let norm = |rows: usize| {
            let bn = batch_norm_with(
                c,
                &[("weight", &|j| 0.5 + 0.3 * j), ("bias", &|j| 0.2 * j - 0.3)],
            );
            // Per-channel offsets and spreads, far from normalised already.
            let x: Vec<f32> = (0..rows * c)
                .map(|i| ((i * 7919) % 1009) as f32 / 100.0 * (1 + i % c) as f32 + (i % c) as f32)
                .collect();
            let x = Var::from_tensor(&Tensor::from_vec(x, (rows, c), &dev).unwrap()).unwrap();
            let r: Vec<f32> = (0..rows * c)
                .map(|i| ((i * 31) % 17) as f32 - 8.0)
                .collect();
            (bn, x, Tensor::from_vec(r, (rows, c), &dev).unwrap())
        };
        // 3,000 rows span several of the fused sums' chunks; one row has no variance.
        for rows in [1usize, 7, 3000] {
            let (fused, x_f, r) = norm(rows);
            let (composed, x_c, _) = norm(rows);
            let y_f = fused.forward(x_f.as_tensor(), true).unwrap();
            let y_c = composed.forward_composed(x_c.as_tensor(), true).unwrap();
            let g_f = (&y_f * &r).unwrap().sum_all().unwrap().backward().unwrap();
            let g_c = (&y_c * &r).unwrap().sum_all().unwrap().backward().unwrap();
            let close = |a: &Tensor, b: &Tensor, what: &str| {
                let a = a.flatten_all().unwrap().to_vec1::<f32>().unwrap();
                let b = b.flatten_all().unwrap().to_vec1::<f32>().unwrap();
                let scale = b.iter().fold(1.0f32, |m, v| m.max(v.abs()));
                for (i, (p, q)) in a.iter().zip(&b).enumerate() {
                    assert!(
                        (p - q).abs() <= 1e-4 * scale,
                        "{rows} rows, {what}[{i}]: {p} vs {q}"
                    );
                }
            };
            close(&y_f, &y_c, "y");
            close(g_f.get(&x_f).unwrap(), g_c.get(&x_c).unwrap(), "dx");
            close(
                g_f.get(&fused.weight).unwrap(),
                g_c.get(&composed.weight).unwrap(),
                "dweight",
            );
            close(
                g_f.get(&fused.bias).unwrap(),
                g_c.get(&composed.bias).unwrap(),
                "dbias",
            );
            close(
                fused.running_mean.as_tensor(),
                composed.running_mean.as_tensor(),
                "running mean",
            );
            close(
                fused.running_var.as_tensor(),
                composed.running_var.as_tensor(),
                "running var",
            );
        }
        // The same bytes on one thread as on three: the sums' chunks do not follow the pool.
        let on = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let (bn, x, r) = norm(5000);
                let y = bn.forward(x.as_tensor(), true).unwrap();
                let g = (&y * &r).unwrap().sum_all().unwrap().backward().unwrap();
                [
                    y,
                    g.get(&x).unwrap().clone(),
                    g.get(&bn.weight).unwrap().clone(),
                ]
                .map(|t| t.flatten_all().unwrap().to_vec1::<f32>().unwrap())
            })
        };
        assert_eq!(on(1), on(3));
    }

    #[test]
    fn the_fused_inference_pass_gives_candles_bytes_and_gradients() {
        let dev = Device::Cpu;
        let c = 6;
        let rows = 2500;
        // One channel's running variance is zero: its scale is 1 / sqrt(eps).
        let bn = batch_norm_with(
            c,
            &[
                ("weight", &|j| 0.7 - 0.2 * j),
                ("bias", &|j| 0.1 * j),
                ("running_mean", &|j| 1.5 * j - 2.0),
                ("running_var", &|j| 0.3 * j * j),
            ],
        );
        let x: Vec<f32> = (0..rows * c)
            .map(|i| ((i * 7919) % 1013) as f32 / 97.0 - 4.0)
            .collect();
        let x = Var::from_tensor(&Tensor::from_vec(x, (rows, c), &dev).unwrap()).unwrap();
        let r: Vec<f32> = (0..rows * c)
            .map(|i| ((i * 13) % 11) as f32 - 5.0)
            .collect();
        let r = Tensor::from_vec(r, (rows, c), &dev).unwrap();
        let bytes = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let running_mean = bytes(bn.running_mean.as_tensor());
        let running_var = bytes(bn.running_var.as_tensor());
        let y_f = bn.forward(x.as_tensor(), false).unwrap();
        let y_c = bn.forward_composed(x.as_tensor(), false).unwrap();
        assert_eq!(bytes(&y_f), bytes(&y_c));
        let g_f = (&y_f * &r).unwrap().sum_all().unwrap().backward().unwrap();
        let g_c = (&y_c * &r).unwrap().sum_all().unwrap().backward().unwrap();
        for (what, v) in [
            ("dx", x.as_tensor()),
            ("dweight", &bn.weight),
            ("dbias", &bn.bias),
        ] {
            let (a, b) = (bytes(g_f.get(v).unwrap()), bytes(g_c.get(v).unwrap()));
            let scale = b.iter().fold(1.0f32, |m, v| m.max(v.abs()));
            for (i, (p, q)) in a.iter().zip(&b).enumerate() {
                assert!((p - q).abs() <= 1e-4 * scale, "{what}[{i}]: {p} vs {q}");
            }
        }
        // Inference leaves the running statistics alone.
        assert_eq!(bytes(bn.running_var.as_tensor()), running_var);
        assert_eq!(bytes(bn.running_mean.as_tensor()), running_mean);
    }

    #[test]
    fn training_normalises_by_the_batch_and_inference_by_the_running_statistics() {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let bn = BatchNorm::new(2, vb.pp("bn0")).unwrap();
        // Column 0: mean 2, biased variance 2/3; column 1: constant 5.
        let x = Tensor::new(&[[1.0f32, 5.0], [2.0, 5.0], [3.0, 5.0]], &Device::Cpu).unwrap();
        let y = bn.forward(&x, true).unwrap().to_vec2::<f32>().unwrap();
        let s = (2.0f64 / 3.0 + BN_EPS).sqrt();
        for (row, v) in [-1.0f64, 0.0, 1.0].iter().enumerate() {
            assert!((f64::from(y[row][0]) - v / s).abs() < 1e-5, "{y:?}");
            assert!(y[row][1].abs() < 1e-5, "{y:?}");
        }
        // One step folded a tenth of the batch's mean and unbiased variance in.
        let mean = bn.running_mean.as_tensor().to_vec1::<f32>().unwrap();
        let var = bn.running_var.as_tensor().to_vec1::<f32>().unwrap();
        assert!((mean[0] - 0.2).abs() < 1e-6 && (mean[1] - 0.5).abs() < 1e-6);
        assert!((var[0] - (0.9 + 0.1)).abs() < 1e-6 && (var[1] - 0.9).abs() < 1e-6);
        // Inference: by the running statistics, row by row.
        let one = Tensor::new(&[[1.2f32, 0.5]], &Device::Cpu).unwrap();
        let z = bn.forward(&one, false).unwrap().to_vec2::<f32>().unwrap();
        assert!((f64::from(z[0][0]) - 1.0 / (1.0 + BN_EPS).sqrt()).abs() < 1e-5);
        assert!(z[0][1].abs() < 1e-6);
        // A one-row training batch normalises to zero without a NaN.
        let lone = bn.forward(&one, true).unwrap().to_vec2::<f32>().unwrap();
        assert!(lone[0].iter().all(|v| v.is_finite() && v.abs() < 1e-3));
        assert!(is_batch_norm_var("sa0.bn1.running_var"));
        assert!(!is_batch_norm_var("sa0.layer1.weight"));
        // Only the `bnI` segments the MLP writes: a layer merely named so is not one.
        assert!(!is_batch_norm_var("scratch_text.bnorm.weight"));
    }
}
