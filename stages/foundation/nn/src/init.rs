//! The seeded weight initialisation both models use: candle's CPU generator cannot be seeded,
//! so every trainable variable is drawn from `langshape_geometry::Rng` in sorted name order.

use candle_core::{Device, Result, Tensor};
use candle_nn::VarMap;
use langshape_geometry::Rng;

use crate::is_batch_norm_var;

/// Overwrites every variable of `varmap` from `seed`, in sorted name order: weights
/// [out, in] uniform in +-sqrt(6 / in) (He, for the ReLU layers), biases in +-1/sqrt(in) of
/// their layer's weight. Batch-norm variables keep their constant start and draw nothing, so
/// a seed gives the same Linear weights with or without batch norm.
pub fn seeded_init(varmap: &VarMap, seed: u64, device: &Device) -> Result<()> {
    let data = varmap
        .data()
        .lock()
        .map_err(|_| candle_core::Error::Msg("variable map lock poisoned".into()))?;
    let mut names: Vec<&String> = data.keys().collect();
    names.sort();
    let mut rng = Rng::from_u64(seed);
    for name in names {
        if is_batch_norm_var(name) {
            continue;
        }
        let var = &data[name];
        let dims = var.dims().to_vec();
        let fan_in = if dims.len() == 2 {
            dims[1]
        } else {
            // a bias: its layer's weight has the fan-in
            let weight = name.trim_end_matches("bias").to_owned() + "weight";
            data.get(&weight)
                .map_or(1, |w| w.dims().get(1).copied().unwrap_or(1))
        };
        let bound = if dims.len() == 2 {
            (6.0 / fan_in as f64).sqrt()
        } else {
            1.0 / (fan_in as f64).sqrt()
        };
        let values: Vec<f32> = (0..var.elem_count())
            .map(|_| rng.range(-bound, bound) as f32)
            .collect();
        var.set(&Tensor::from_vec(values, dims, device)?)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use candle_core::DType;
    use candle_nn::{Init, VarBuilder};

    use super::*;

    #[test]
    fn a_seed_gives_the_same_weights_in_the_he_bounds_and_batch_norm_draws_nothing() {
        let make = |seed: u64| {
            let map = VarMap::new();
            let vb = VarBuilder::from_varmap(&map, DType::F32, &Device::Cpu);
            vb.get_with_hints((4, 6), "layer0.weight", Init::Const(0.0))
                .unwrap();
            vb.get_with_hints(4, "layer0.bias", Init::Const(0.0))
                .unwrap();
            vb.get_with_hints(4, "bn0.weight", Init::Const(1.0))
                .unwrap();
            seeded_init(&map, seed, &Device::Cpu).unwrap();
            let data = map.data().lock().unwrap();
            let get = |n: &str| {
                data[n]
                    .as_tensor()
                    .flatten_all()
                    .unwrap()
                    .to_vec1::<f32>()
                    .unwrap()
            };
            (get("layer0.weight"), get("layer0.bias"), get("bn0.weight"))
        };
        let (w, b, bn) = make(7);
        assert_eq!(make(7).0, w);
        assert_ne!(make(8).0, w);
        let (wb, bb) = ((6.0f64 / 6.0).sqrt() as f32, (1.0 / 6f64.sqrt()) as f32);
        assert!(w.iter().all(|v| v.abs() <= wb) && b.iter().all(|v| v.abs() <= bb));
        assert_eq!(bn, vec![1.0; 4]);
    }
}
