//! `langshape bench`: per-object, single-core timings of the per-object stages (label
//! transfer, rendering) on procedural objects, the figures quoted in the README.

use std::time::Instant;

use langshape_geometry::Similarity;
use langshape_label_transfer::TransferParams;
use langshape_render::RenderParams;
use langshape_schema::CATEGORIES;

use crate::engine::EngineError;
use crate::manifest::ScaleRanges;

/// Fastest of `repeats` runs of `f`, in seconds.
fn best_of<T>(repeats: u32, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let v = f();
        best = best.min(t.elapsed().as_secs_f64());
        last = Some(v);
    }
    match last {
        Some(v) => (best, v),
        None => (best, f()),
    }
}

pub fn run(per_category: u32, seed: u64, repeats: u32) -> Result<(), EngineError> {
    let scale = ScaleRanges::default();
    let transfer_params = TransferParams::default();
    let render_params = RenderParams::default();
    println!(
        "{:<11} {:>9} {:>14} {:>12} {:>10}",
        "category", "triangles", "transfer_s", "render_s", "generate_s"
    );
    let (mut sum_t, mut sum_r, mut n) = (0.0, 0.0, 0u32);
    let (mut max_t, mut max_r) = (0.0f64, 0.0f64);
    for category in &CATEGORIES {
        for i in 0..per_category {
            let (gen_s, obj) = best_of(1, || {
                langshape_source::generate::procedural_tree_object(seed, category, i)
            });
            let [lo, hi] = scale.get(category.name).unwrap_or([0.1, 0.3]);
            let extent = obj.mesh.aabb().extents().into_iter().fold(0.0f64, f64::max);
            let mesh = obj.mesh.transformed(&Similarity::from_scaling(
                0.5 * (lo + hi) / extent.max(1e-9),
            ));
            let labels: Vec<u8> = obj
                .point_labels_local
                .iter()
                .map(|l| category.global_label(*l).unwrap_or(0))
                .collect();
            let id = format!("{}/{}", category.synset, obj.model_id);
            let (t_s, transfer) = best_of(repeats, || {
                langshape_label_transfer::align_and_transfer(
                    &mesh,
                    &obj.points_v0,
                    &labels,
                    &transfer_params,
                    seed,
                    &id,
                )
            });
            let face_labels = match transfer {
                Ok(t) => t.face_labels.labels,
                Err(e) => {
                    println!("{:<11} label transfer failed: {e}", category.name);
                    continue;
                }
            };
            let (r_s, rendered) = best_of(repeats, || {
                langshape_render::render_object(
                    &mesh,
                    &face_labels,
                    &id,
                    category.name,
                    seed,
                    &render_params,
                )
            });
            if let Err(e) = rendered {
                println!("{:<11} render failed: {e}", category.name);
                continue;
            }
            println!(
                "{:<11} {:>9} {:>14.4} {:>12.4} {:>10.4}",
                category.name,
                mesh.triangles.len(),
                t_s,
                r_s,
                gen_s
            );
            sum_t += t_s;
            sum_r += r_s;
            max_t = max_t.max(t_s);
            max_r = max_r.max(r_s);
            n += 1;
        }
    }
    if n > 0 {
        println!(
            "mean per object, one core: label transfer {:.4} s (max {:.4}), render 12 views + full cloud {:.4} s (max {:.4}) over {n} objects",
            sum_t / n as f64,
            max_t,
            sum_r / n as f64,
            max_r
        );
    }
    Ok(())
}
