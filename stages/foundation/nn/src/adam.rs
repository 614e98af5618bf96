//! Adam (Kingma & Ba) with its moment estimates as named tensors, so a checkpoint holds the
//! optimiser state and a resumed run takes the same steps an uninterrupted one would.
//!
//! candle-nn's `AdamW` keeps its moments private; resuming from one would restart them at
//! zero and take a few hundred steps of warm-up-sized updates again.

use std::collections::HashMap;

use candle_core::{Tensor, Var};

/// Why an optimiser state does not load, or a step failed.
#[derive(Debug, thiserror::Error)]
pub enum AdamError {
    /// A saved state lacks a variable's moment or has it in another shape.
    #[error("optimiser state: {0}")]
    State(String),
    /// A tensor operation failed.
    #[error("candle: {0}")]
    Candle(#[from] candle_core::Error),
}

/// The paper's optimiser settings (PyTorch's defaults besides the learning rate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamParams {
    /// Step size.
    pub learning_rate: f64,
    /// Decay of the first-moment (mean) estimate per step.
    pub beta1: f64,
    /// Decay of the second-moment (uncentred variance) estimate per step.
    pub beta2: f64,
    /// Added to the root of the second moment so the update stays finite.
    pub eps: f64,
}

impl AdamParams {
    /// PyTorch's betas (0.9, 0.999) and eps (1e-8) with the given learning rate.
    pub fn with_learning_rate(learning_rate: f64) -> Self {
        Self {
            learning_rate,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

/// Adam over a fixed, name-sorted list of variables.
pub struct Adam {
    params: AdamParams,
    vars: Vec<(String, Var)>,
    first_moment: Vec<Tensor>,
    second_moment: Vec<Tensor>,
    steps: u64,
}

impl Adam {
    /// Fresh zero moments for `vars` (sorted by name here, whatever order they come in).
    pub fn new(mut vars: Vec<(String, Var)>, params: AdamParams) -> Result<Self, AdamError> {
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let first_moment = vars
            .iter()
            .map(|(_, v)| v.as_tensor().zeros_like())
            .collect::<Result<Vec<_>, _>>()?;
        let second_moment = first_moment.clone();
        Ok(Self {
            params,
            vars,
            first_moment,
            second_moment,
            steps: 0,
        })
    }

    /// Optimiser steps taken (Adam's bias correction needs it).
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The step size of every update.
    pub fn learning_rate(&self) -> f64 {
        self.params.learning_rate
    }

    /// Back-propagates `loss` and applies one update to every variable that got a gradient.
    pub fn backward_step(&mut self, loss: &Tensor) -> Result<(), AdamError> {
        let grads = loss.backward()?;
        self.steps += 1;
        let p = self.params;
        let t = self.steps as i32;
        let correction1 = 1.0 - p.beta1.powi(t);
        let correction2 = 1.0 - p.beta2.powi(t);
        for (i, (_, var)) in self.vars.iter().enumerate() {
            let Some(g) = grads.get(var.as_tensor()) else {
                continue;
            };
            let m = ((&self.first_moment[i] * p.beta1)? + (g * (1.0 - p.beta1))?)?;
            let v = ((&self.second_moment[i] * p.beta2)? + (g.sqr()? * (1.0 - p.beta2))?)?;
            let m_hat = (&m / correction1)?;
            let v_hat = (&v / correction2)?;
            let update = (m_hat / (v_hat.sqrt()? + p.eps)?)?;
            var.set(&var.as_tensor().sub(&(update * p.learning_rate)?)?)?;
            self.first_moment[i] = m;
            self.second_moment[i] = v;
        }
        Ok(())
    }

    /// The moments as `m.NAME` / `v.NAME` tensors (for a safetensors file).
    pub fn state(&self) -> HashMap<String, Tensor> {
        let mut out = HashMap::with_capacity(2 * self.vars.len());
        for (i, (name, _)) in self.vars.iter().enumerate() {
            out.insert(format!("m.{name}"), self.first_moment[i].clone());
            out.insert(format!("v.{name}"), self.second_moment[i].clone());
        }
        out
    }

    /// Restores moments written by [`Adam::state`] after `steps` updates; every variable must
    /// be present with its own shape, so the state of another model cannot half-load.
    pub fn load_state(
        &mut self,
        state: &HashMap<String, Tensor>,
        steps: u64,
    ) -> Result<(), AdamError> {
        for (i, (name, var)) in self.vars.iter().enumerate() {
            for (prefix, slot) in [
                ("m", &mut self.first_moment[i]),
                ("v", &mut self.second_moment[i]),
            ] {
                let key = format!("{prefix}.{name}");
                let t = state
                    .get(&key)
                    .ok_or_else(|| AdamError::State(format!("no `{key}`")))?;
                if t.dims() != var.dims() {
                    return Err(AdamError::State(format!(
                        "`{key}` is {:?}, the variable {:?}",
                        t.dims(),
                        var.dims()
                    )));
                }
                *slot = t.to_device(var.device())?;
            }
        }
        self.steps = steps;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device};

    fn quadratic_loss(x: &Var) -> Tensor {
        // (x - 3)^2 summed: the minimum is at 3
        (x.as_tensor() - 3.0)
            .unwrap()
            .sqr()
            .unwrap()
            .sum_all()
            .unwrap()
    }

    #[test]
    fn first_step_matches_the_formula() {
        // after one step from zero moments Adam moves each coordinate by lr * sign(g)
        let x = Var::from_tensor(&Tensor::new(&[0f32, 5.0], &Device::Cpu).unwrap()).unwrap();
        let mut adam = Adam::new(
            vec![("x".into(), x.clone())],
            AdamParams::with_learning_rate(0.1),
        )
        .unwrap();
        adam.backward_step(&quadratic_loss(&x)).unwrap();
        let v = x.as_tensor().to_vec1::<f32>().unwrap();
        assert!((v[0] - 0.1).abs() < 1e-5, "{v:?}");
        assert!((v[1] - 4.9).abs() < 1e-5, "{v:?}");
    }

    #[test]
    fn resumed_state_takes_the_same_steps() {
        // 20 steps, the optimiser rebuilt before step `split`: restored from the saved
        // moments, or (`restore` false, what candle's AdamW would allow) from zero.
        let run = |split: Option<usize>, restore: bool| {
            let x =
                Var::from_tensor(&Tensor::new(&[0f32, 5.0, -2.0], &Device::Cpu).unwrap()).unwrap();
            let fresh = || {
                Adam::new(
                    vec![("x".into(), x.clone())],
                    AdamParams::with_learning_rate(0.05),
                )
                .unwrap()
            };
            let mut adam = fresh();
            for i in 0..20 {
                if split == Some(i) {
                    let (state, steps) = (adam.state(), adam.steps());
                    adam = fresh();
                    if restore {
                        adam.load_state(&state, steps).unwrap();
                    }
                }
                adam.backward_step(&quadratic_loss(&x)).unwrap();
            }
            x.as_tensor().to_vec1::<f32>().unwrap()
        };
        let straight = run(None, true);
        assert_eq!(straight, run(Some(7), true));
        // a restart from zero moments lands elsewhere
        assert_ne!(straight, run(Some(7), false));
    }

    #[test]
    fn state_of_another_shape_is_refused() {
        let x = Var::zeros(3, DType::F32, &Device::Cpu).unwrap();
        let mut adam =
            Adam::new(vec![("x".into(), x)], AdamParams::with_learning_rate(0.1)).unwrap();
        let mut state = HashMap::new();
        state.insert(
            "m.x".to_owned(),
            Tensor::zeros(4, DType::F32, &Device::Cpu).unwrap(),
        );
        state.insert(
            "v.x".to_owned(),
            Tensor::zeros(4, DType::F32, &Device::Cpu).unwrap(),
        );
        assert!(adam.load_state(&state, 1).is_err());
        state.remove("v.x");
        assert!(adam.load_state(&HashMap::new(), 1).is_err());
    }
}
