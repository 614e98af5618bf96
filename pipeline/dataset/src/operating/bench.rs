//! `langshape bench`: per-object, single-core timings of the per-object stages (label
//! transfer, rendering, grasp sampling, VHACD decomposition and MuJoCo grasp trials) on
//! procedural objects, for a quick check of one stage (`langshape bench MANIFEST` is the
//! end-to-end harness, `throughput.rs`).

use std::time::Instant;

use langshape_geometry::Similarity;
use langshape_label_transfer::TransferParams;
use langshape_render::RenderParams;
use langshape_schema::CATEGORIES;

use crate::DatasetError;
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

/// Sums and maxima of the per-object figures, for the closing summary lines.
#[derive(Default)]
struct Totals {
    objects: u32,
    transfer_s: (f64, f64),
    render_s: (f64, f64),
    parts: u32,
    grasp_s: f64,
    grasp_max_s_per_part: f64,
    vhacd_objects: u32,
    vhacd_s: (f64, f64),
    /// Convex pieces, and their largest protrusion outside the mesh (sum, max), millimetres.
    pieces: u64,
    proud_mm: (f64, f64),
    trial_s: f64,
    trials: u64,
    successes: u64,
    initial_penetrations: u64,
    /// Grasps whose open hand met a piece before and after the clearance cuts, and the cuts.
    clearance: (u64, u64, u64),
}

/// Adds `v` to a (sum, max) pair.
fn add(acc: &mut (f64, f64), v: f64) {
    acc.0 += v;
    acc.1 = acc.1.max(v);
}

/// The stages' shared settings, at their defaults.
struct Settings {
    scale: ScaleRanges,
    transfer: TransferParams,
    render: RenderParams,
    label: langshape_grasp_label::LabelParams,
    gripper: langshape_geometry::gripper::GripperConfig,
    grasp: langshape_grasp_sample::GraspParams,
}

/// Runs the per-object micro-benchmark: `per_category` procedural objects of every category,
/// each stage timed on one core (fastest of `repeats`), one line per object and a summary.
pub fn run(per_category: u32, seed: u64, repeats: u32) -> Result<(), DatasetError> {
    let settings = Settings {
        scale: ScaleRanges::default(),
        transfer: TransferParams::default(),
        render: RenderParams::default(),
        label: langshape_grasp_label::LabelParams::default(),
        gripper: langshape_geometry::gripper::GripperConfig::default(),
        grasp: langshape_grasp_sample::GraspParams::default(),
    };
    crate::outln!(
        "{:<11} {:>9} {:>14} {:>12} {:>10} {:>14} {:>8} {:>9} {:>9} {:>8}",
        "category",
        "triangles",
        "transfer_s",
        "render_s",
        "generate_s",
        "grasp_ms_part",
        "accept",
        "vhacd_s",
        "trial_ms",
        "success"
    );
    let mut totals = Totals::default();
    for category in &CATEGORIES {
        for i in 0..per_category {
            bench_object(category, i, seed, repeats, &settings, &mut totals)?;
        }
    }
    print_totals(&totals)?;
    Ok(())
}

/// Times every stage on one procedural object and prints its line.
fn bench_object(
    category: &'static langshape_schema::Category,
    i: u32,
    seed: u64,
    repeats: u32,
    settings: &Settings,
    totals: &mut Totals,
) -> Result<(), crate::StdoutClosed> {
    let (gen_s, obj) = best_of(1, || {
        langshape_source::generate::procedural_tree_object(seed, category, i)
    });
    let [lo, hi] = settings.scale.get(category.name).unwrap_or([0.1, 0.3]);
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
            &settings.transfer,
            seed,
            &id,
        )
    });
    let face_labels = match transfer {
        Ok(t) => t.face_labels.labels,
        Err(e) => {
            crate::outln!("{:<11} label transfer failed: {e}", category.name);
            return Ok(());
        }
    };
    let (r_s, rendered) = best_of(repeats, || {
        langshape_render::render_object(
            &mesh,
            &face_labels,
            &id,
            category.name,
            seed,
            &settings.render,
        )
    });
    let clouds = match rendered {
        Ok(c) => c,
        Err(e) => {
            crate::outln!("{:<11} render failed: {e}", category.name);
            return Ok(());
        }
    };
    // Grasp sampling on every part, with the render's placements for reachability.
    let mut places = std::collections::BTreeMap::new();
    for c in &clouds {
        if let (Some(p), Some(m)) = (c.placement, c.world_from_object) {
            places
                .entry(p)
                .or_insert_with(|| langshape_geometry::pose_from_row_major(&m));
        }
    }
    let places: Vec<_> = places.into_values().collect();
    let mut parts: Vec<u8> = face_labels.clone();
    parts.sort_unstable();
    parts.dedup();
    let (g_s, grasps) = best_of(repeats, || {
        langshape_grasp_sample::sample_object_grasps(
            &mesh,
            &face_labels,
            &parts,
            &places,
            &settings.gripper,
            &settings.grasp,
            seed,
            &id,
        )
    });
    let (accepted, trials) = match &grasps {
        Ok(g) => g.iter().fold((0usize, 0u32), |(a, t), p| {
            (a + p.grasps.len(), t + p.trials)
        }),
        Err(e) => {
            crate::outln!("{:<11} grasp sampling failed: {e}", category.name);
            (0, 0)
        }
    };
    let (v_s, trial_ms, success) = match &grasps {
        Ok(parts) => bench_labels(category, &mesh, parts, repeats, settings, totals)?,
        Err(_) => (f64::NAN, f64::NAN, f64::NAN),
    };
    let g_part = g_s / parts.len().max(1) as f64;
    totals.grasp_s += g_s;
    totals.grasp_max_s_per_part = totals.grasp_max_s_per_part.max(g_part);
    totals.parts += parts.len() as u32;
    crate::outln!(
        "{:<11} {:>9} {:>14.4} {:>12.4} {:>10.4} {:>14.2} {:>8.3} {:>9.3} {:>9.2} {:>8.2}",
        category.name,
        mesh.triangles.len(),
        t_s,
        r_s,
        gen_s,
        g_part * 1e3,
        accepted as f64 / trials.max(1) as f64,
        v_s,
        trial_ms,
        success
    );
    add(&mut totals.transfer_s, t_s);
    add(&mut totals.render_s, r_s);
    totals.objects += 1;
    Ok(())
}

/// MuJoCo labels on one core: the decomposition (uncached, with the cuts for the sampled
/// grasps) and every sampled grasp's trial.
/// Returns the decomposition's seconds, ms per trial and the success rate.
fn bench_labels(
    category: &langshape_schema::Category,
    mesh: &langshape_geometry::Mesh,
    parts: &[langshape_grasp_sample::PartGrasps],
    repeats: u32,
    settings: &Settings,
    totals: &mut Totals,
) -> Result<(f64, f64, f64), crate::StdoutClosed> {
    let poses: Vec<_> = parts
        .iter()
        .flat_map(|p| p.grasps.iter())
        .map(|g| {
            (
                langshape_geometry::pose_from_row_major(&g.object_from_grasp),
                g.open_width_m,
            )
        })
        .collect();
    // The middle of the category's default mass range, as a build would draw it on average.
    let [lo, hi] = crate::manifest::MassRanges::default()
        .get(category.name)
        .unwrap_or([0.2, 0.4]);
    let mass_kg = 0.5 * (lo + hi);
    // The decomposition (uncached) and the cuts for the sampled grasps, as a build makes them.
    let (v_s, scene) = best_of(repeats, || {
        let d = langshape_grasp_label::decompose(mesh, &settings.label.vhacd)?;
        let proud = d.max_protrusion_m;
        let (d, scene, c) = langshape_grasp_label::clear_sampled_grasps(
            mesh,
            d,
            mass_kg,
            &settings.gripper,
            &settings.label,
            &poses,
        )?;
        Ok::<_, langshape_grasp_label::LabelError>((d.pieces.len(), proud, scene, c))
    });
    add(&mut totals.vhacd_s, v_s);
    totals.vhacd_objects += 1;
    let scene = match scene {
        Ok((pieces, proud, s, c)) => {
            totals.pieces += pieces as u64;
            totals.clearance.0 += u64::from(c.grasps_met);
            totals.clearance.1 += u64::from(c.grasps_still_met);
            totals.clearance.2 += u64::from(c.cuts);
            add(&mut totals.proud_mm, f64::from(proud.unwrap_or(0.0)) * 1e3);
            s
        }
        Err(e) => {
            crate::outln!("{:<11} grasp-label scene failed: {e}", category.name);
            return Ok((v_s, f64::NAN, f64::NAN));
        }
    };
    let Ok(mut data) = scene.make_data() else {
        return Ok((v_s, f64::NAN, f64::NAN));
    };
    if poses.is_empty() {
        return Ok((v_s, f64::NAN, f64::NAN));
    }
    let t = Instant::now();
    let outcomes: Vec<_> = poses
        .iter()
        .map(|(pose, w)| scene.run_trial(&mut data, pose, *w))
        .collect();
    let secs = t.elapsed().as_secs_f64();
    let ok = outcomes.iter().filter(|o| o.success).count();
    totals.initial_penetrations += outcomes
        .iter()
        .filter(|o| o.failure == Some(langshape_grasp_label::FailureReason::InitialPenetration))
        .count() as u64;
    totals.trial_s += secs;
    totals.trials += poses.len() as u64;
    totals.successes += ok as u64;
    Ok((
        v_s,
        secs / poses.len() as f64 * 1e3,
        ok as f64 / poses.len() as f64,
    ))
}

/// The summary lines under the per-object table.
fn print_totals(t: &Totals) -> Result<(), crate::StdoutClosed> {
    if t.objects > 0 {
        let n = f64::from(t.objects);
        crate::outln!(
            "mean per object, one core: label transfer {:.4} s (max {:.4}), render 12 views + full cloud {:.4} s (max {:.4}) over {} objects",
            t.transfer_s.0 / n,
            t.transfer_s.1,
            t.render_s.0 / n,
            t.render_s.1,
            t.objects
        );
    }
    if t.parts > 0 {
        crate::outln!(
            "grasp sampling, one core: {:.2} ms per part (max {:.2}) over {} parts; accept = grasps kept per trial",
            t.grasp_s / f64::from(t.parts) * 1e3,
            t.grasp_max_s_per_part * 1e3,
            t.parts
        );
    }
    if t.vhacd_objects > 0 {
        crate::outln!(
            "grasp labels, one core: VHACD {:.3} s per object (max {:.3}) over {} objects, {:.1} pieces per object standing at most {:.2} mm outside the mesh (mean of objects; max {:.2}); grasps meeting a piece {} before the clearance cuts, {} after ({} cuts); MuJoCo {:.2} ms per grasp trial over {} trials, success {:.2}, initial penetrations {}",
            t.vhacd_s.0 / f64::from(t.vhacd_objects),
            t.vhacd_s.1,
            t.vhacd_objects,
            t.pieces as f64 / f64::from(t.vhacd_objects),
            t.proud_mm.0 / f64::from(t.vhacd_objects),
            t.proud_mm.1,
            t.clearance.0,
            t.clearance.1,
            t.clearance.2,
            t.trial_s / t.trials.max(1) as f64 * 1e3,
            t.trials,
            t.successes as f64 / t.trials.max(1) as f64,
            t.initial_penetrations
        );
    }
    Ok(())
}
