//! Timings of the grounding crate's hot paths (not a test): FPS, ball query and 3-NN on a
//! 2,048-point cloud, the hierarchy of the default config, and forward / forward+backward+Adam
//! of the default 2,048-point model on a batch (with `bn`: the model with batch norm).
//! `cargo run --release -p langshape-grounding --example grounding_bench -- [BATCH] [bn]`

use std::time::Instant;

use candle_core::Device;
use langshape_cloud::{ball_query, farthest_point_sample, three_nn_weights};
use langshape_geometry::Rng;
use langshape_grounding::{
    GroundingBatch, GroundingConfig, GroundingModel, PointHierarchy, Trainer, normalize_unit_sphere,
};

fn best_of<F: FnMut()>(repeats: usize, mut f: F) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..repeats {
        let t = Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
    }
    best
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let batch_size: usize = std::env::args().nth(1).map_or(Ok(8), |s| s.parse())?;
    let device = if cfg!(feature = "cuda") {
        Device::new_cuda(0)?
    } else {
        Device::Cpu
    };
    let mut config = GroundingConfig::paper_2048(384);
    config.batch_norm = std::env::args().nth(2).as_deref() == Some("bn");
    let mut rng = Rng::from_u64(1);
    let clouds: Vec<Vec<[f32; 3]>> = (0..batch_size)
        .map(|_| {
            let raw: Vec<[f32; 3]> = (0..config.num_points)
                .map(|_| {
                    let v = rng.unit_vector();
                    [v[0] as f32, (0.6 * v[1]) as f32, (0.3 * v[2]) as f32]
                })
                .collect();
            normalize_unit_sphere(&raw)
        })
        .collect();
    let cloud = &clouds[0];

    let mut idx = vec![0u32; 512];
    let mut scratch = vec![0f32; cloud.len()];
    let fps = best_of(20, || {
        farthest_point_sample(cloud, &mut idx, &mut scratch).unwrap_or(())
    });
    let centres: Vec<[f32; 3]> = idx.iter().map(|&i| cloud[i as usize]).collect();
    let mut group = vec![0u32; 512 * 32];
    let bq = best_of(20, || {
        ball_query(cloud, &centres, 0.2, 32, &mut group).unwrap_or(())
    });
    let mut nn_idx = vec![0u32; 3 * cloud.len()];
    let mut nn_w = vec![0f32; 3 * cloud.len()];
    let nn = best_of(20, || {
        three_nn_weights(cloud, &centres, &mut nn_idx, &mut nn_w).unwrap_or(())
    });
    let hier_t = Instant::now();
    let hierarchies: Vec<PointHierarchy> = clouds
        .iter()
        .map(|c| PointHierarchy::build(c, &config))
        .collect::<Result<_, _>>()?;
    let hier = hier_t.elapsed().as_secs_f64() / batch_size as f64;
    println!(
        "2048 points: FPS 512 {:.3} ms, ball query 512x32 r0.2 {:.3} ms, 3-NN 2048->512 {:.3} ms",
        fps * 1e3,
        bq * 1e3,
        nn * 1e3
    );
    println!(
        "hierarchy (3 SA + 3 FP levels) per cloud: {:.2} ms",
        hier * 1e3
    );

    // One batch norm on the first grouping level's shape, fused against candle's operations,
    // timed in turn so a loaded machine slows both alike.
    let bn_rows = batch_size * 512 * 32;
    let varmap = candle_nn::VarMap::new();
    let bn = langshape_nn::BatchNorm::new(
        64,
        candle_nn::VarBuilder::from_varmap(&varmap, candle_core::DType::F32, &device),
    )?;
    let x = candle_core::Tensor::randn(0f32, 1f32, (bn_rows, 64), &device)?;
    let mut bn_times = [f64::INFINITY; 4];
    for _ in 0..5 {
        for (k, t) in bn_times.iter_mut().enumerate() {
            let train = k < 2;
            let started = Instant::now();
            let y = if k % 2 == 0 {
                bn.forward(&x, train)?
            } else {
                bn.forward_composed(&x, train)?
            };
            if train {
                y.sum_all()?.backward()?;
            }
            *t = t.min(started.elapsed().as_secs_f64());
        }
    }
    println!(
        "batch norm [{bn_rows}, 64]: training forward+backward {:.3} s fused, {:.3} s composed; inference {:.3} s fused, {:.3} s composed",
        bn_times[0], bn_times[1], bn_times[2], bn_times[3]
    );

    let sentences: Vec<Vec<f32>> = (0..batch_size)
        .map(|_| (0..384).map(|_| rng.range(-0.1, 0.1) as f32).collect())
        .collect();
    let masks: Vec<Vec<bool>> = clouds
        .iter()
        .map(|c| c.iter().map(|p| p[0] > 0.0).collect())
        .collect();
    let batch = GroundingBatch::new(&config, &hierarchies, &sentences, Some(&masks), &device)?;
    let config_bn = config.batch_norm;
    let model = GroundingModel::new(config, &device)?;
    let fwd = best_of(3, || {
        model.forward(&batch).map(|_| ()).unwrap_or(());
    });
    let mut trainer = Trainer::new(model, 1e-3)?;
    let mut losses = Vec::new();
    let step = best_of(3, || losses.push(trainer.step(&batch).unwrap_or(f32::NAN)));
    println!(
        "batch {batch_size} x 2048 on {device:?}, batch norm {}: forward {:.3} s, forward+backward+Adam {:.3} s ({:.1} ms per cloud); losses {losses:?}",
        config_bn,
        fwd,
        step,
        step * 1e3 / batch_size as f64
    );
    Ok(())
}
