//! Network layers shared by the grounding model and the grasp scorer (both PointNet++-style
//! encoders on candle): batch norm with running statistics, which candle-nn's own lacks in a
//! form whose statistics a `VarMap` checkpoint saves, and Adam with its moments as named
//! tensors, which candle-nn's `AdamW` keeps private (so a resumed training would restart them).
//!
//! Pure: tensors in, tensors out; no files, no seeds (the constant start draws nothing from
//! a model's seeded initialiser, so a seed gives the same Linear weights with or without it).

mod adam;
pub use adam::{Adam, AdamError, AdamParams};

use candle_core::{Result, Tensor, Var};
use candle_nn::{Init, VarBuilder};

/// Batch statistics decay into the running ones by this much per training step (PyTorch's
/// default, which PointNet++ and PointNetGPD train with).
pub const BN_MOMENTUM: f64 = 0.1;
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

    pub fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let normalised = if train {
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
            let decay = |running: &Var, batch: &Tensor, scale: f64| -> Result<()> {
                let batch = (batch.detach().flatten_all()? * (scale * BN_MOMENTUM))?;
                running.set(&((running.as_tensor() * (1.0 - BN_MOMENTUM))? + batch)?)
            };
            decay(&self.running_mean, &mean, 1.0)?;
            decay(&self.running_var, &var, unbias)?;
            centred.broadcast_div(&(var + BN_EPS)?.sqrt()?)?
        } else {
            let width = self.running_mean.dim(0)?;
            let mean = self.running_mean.as_detached_tensor().reshape((1, width))?;
            let var = self.running_var.as_detached_tensor().reshape((1, width))?;
            x.broadcast_sub(&mean)?
                .broadcast_div(&(var + BN_EPS)?.sqrt()?)?
        };
        let width = self.weight.dim(0)?;
        normalised
            .broadcast_mul(&self.weight.reshape((1, width))?)?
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
