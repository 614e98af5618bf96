//! `--preview`: the cloud from a 3/4 view, grounded points red (deeper with probability), the rest
//! grey, the query as a caption.

use super::*;
use anyhow::Result;
use anyhow::bail;
use langshape_preview::Camera;
use langshape_preview::Canvas;
use langshape_preview::Viewport;
use langshape_preview::encode_png;
use langshape_preview::raster::Frame;
use langshape_preview::raster::mix;
use langshape_preview::raster::scale;
use nalgebra::Point3;

// ---------------------------------------------------------------------------------------
// Preview
/// Size of `--preview` images: a 1024 x 720 panel over a caption band of four text lines.
pub const PREVIEW_WIDTH_PX: usize = 1024;

/// Height of the cloud panel of `--preview` images, pixels.
pub const PREVIEW_PANEL_H_PX: usize = 720;

pub(crate) const TEXT_SCALE: usize = 2;

pub(crate) const CELL_PX: usize = langshape_preview::text::GLYPH_PX * TEXT_SCALE;

pub(crate) const LINE_PX: usize = CELL_PX + 8;

pub(crate) const PAD_PX: usize = 16;

pub(crate) const CAPTION_LINES: usize = 4;

/// Total height of `--preview` images (panel, padding and caption), pixels.
pub const PREVIEW_HEIGHT_PX: usize = PREVIEW_PANEL_H_PX + 2 * PAD_PX + CAPTION_LINES * LINE_PX;

pub(crate) const SUPERSAMPLE: usize = 2;

pub(crate) const REST_COLOUR: [u8; 3] = [170, 172, 178];

pub(crate) const LOW_RED: [u8; 3] = [244, 150, 128];

pub(crate) const HIGH_RED: [u8; 3] = [196, 20, 24];

pub(crate) const INK: [u8; 3] = [30, 32, 38];

pub(crate) const MUTED: [u8; 3] = [110, 116, 128];

pub(crate) const RULE: [u8; 3] = [214, 216, 222];

/// Grounded points red (deeper with probability), the rest grey with a faint tint.
pub(crate) fn point_colour(p: f32, grounded: bool, threshold: f32) -> [u8; 3] {
    if grounded {
        mix(
            LOW_RED,
            HIGH_RED,
            (p - threshold) / (1.0 - threshold).max(1e-6),
        )
    } else {
        mix(REST_COLOUR, LOW_RED, 0.35 * p / threshold.max(1e-6))
    }
}

/// Draws the cloud from a 3/4 view (+y up, as ShapeNet objects stand) with the grounded
/// points in red and the query as the caption; a PNG of
/// [`PREVIEW_WIDTH_PX`] x [`PREVIEW_HEIGHT_PX`].
pub fn preview_png(points_m: &[[f32; 3]], g: &Grounded, query: &str) -> Result<Vec<u8>> {
    if points_m.len() != g.probability.len() {
        bail!(
            "{} points but {} probabilities",
            points_m.len(),
            g.probability.len()
        );
    }
    let mut min = [f64::INFINITY; 3];
    let mut max = [f64::NEG_INFINITY; 3];
    for p in points_m {
        for k in 0..3 {
            min[k] = min[k].min(f64::from(p[k]));
            max[k] = max[k].max(f64::from(p[k]));
        }
    }
    let cam = Camera::three_quarter(min, max);
    let projected: Vec<Option<([f64; 2], f64)>> = points_m
        .iter()
        .map(|p| {
            cam.project(&Point3::new(
                f64::from(p[0]),
                f64::from(p[1]),
                f64::from(p[2]),
            ))
        })
        .collect();
    let mut min_px = [f64::INFINITY; 2];
    let mut max_px = [f64::NEG_INFINITY; 2];
    let (mut z_min, mut z_max, mut z_sum, mut visible) = (f64::INFINITY, 0f64, 0f64, 0usize);
    for (uv, z) in projected.iter().flatten() {
        for k in 0..2 {
            min_px[k] = min_px[k].min(uv[k]);
            max_px[k] = max_px[k].max(uv[k]);
        }
        z_min = z_min.min(*z);
        z_max = z_max.max(*z);
        z_sum += z;
        visible += 1;
    }
    if visible == 0 {
        bail!("no point of the cloud is in front of the preview camera");
    }
    let (w, h) = (PREVIEW_WIDTH_PX, PREVIEW_PANEL_H_PX);
    let vp = Viewport::fit(min_px, max_px, w as f64, h as f64, 0.06);
    let ss = SUPERSAMPLE as f64;
    let vp_ss = Viewport {
        scale: vp.scale * ss,
        offset_px: [vp.offset_px[0] * ss, vp.offset_px[1] * ss],
    };
    // Splats sized so the visible points about cover the cloud's projected box: a surface,
    // not dust, for any point count.
    let area_px =
        (max_px[0] - min_px[0]).max(1e-9) * (max_px[1] - min_px[1]).max(1e-9) * vp.scale * vp.scale;
    let radius_px = (0.55 * (area_px / visible as f64).sqrt()).clamp(1.2, 5.0);
    let z_mean = z_sum / visible as f64;
    let z_span = (z_max - z_min).max(1e-9);
    let mut frame = Frame::new(
        w * SUPERSAMPLE,
        h * SUPERSAMPLE,
        [250, 250, 248],
        [226, 228, 232],
    );
    for (i, pr) in projected.iter().enumerate() {
        let Some((uv, z)) = pr else { continue };
        let depth_t = (z - z_min) / z_span;
        let colour = scale(
            point_colour(g.probability[i], g.mask[i], g.threshold),
            (1.0 - 0.25 * depth_t) as f32,
        );
        let r = radius_px * (z_mean / z).clamp(0.5, 2.0) * ss;
        frame.splat(vp_ss.apply(*uv), r, *z as f32, colour);
    }
    let mut canvas = Canvas::new(w, PREVIEW_HEIGHT_PX, [255, 255, 255]);
    frame.resolve(SUPERSAMPLE, &mut canvas, 0, 0);

    // Caption: the result, a probability scale, then the query (at most three lines).
    let top = PREVIEW_PANEL_H_PX;
    canvas.fill_rect(0, top, w, 1, RULE);
    let mut y = top + PAD_PX;
    canvas.fill_rect(PAD_PX, y, CELL_PX - 2, CELL_PX - 2, HIGH_RED);
    let n = g.probability.len();
    let k = g.grounded_points();
    let heading = if k == 0 {
        format!(
            "nothing grounded: no point of {n} has p > {:.2}",
            g.threshold
        )
    } else {
        format!(
            "grounded: {k} of {n} points ({:.1}%), p > {:.2}",
            100.0 * k as f64 / n as f64,
            g.threshold
        )
    };
    canvas.text(PAD_PX + CELL_PX + 6, y, &heading, TEXT_SCALE, MUTED, false);
    y += LINE_PX;
    // The probability scale in the panel's top-right corner, in the colours of the points.
    let bar_w = 160;
    let bar_x = w - PAD_PX - bar_w - CELL_PX - 4;
    let label = "probability 0";
    canvas.text(
        bar_x - 4 - langshape_preview::text::text_width_px(label, TEXT_SCALE),
        PAD_PX,
        label,
        TEXT_SCALE,
        MUTED,
        false,
    );
    for dx in 0..bar_w {
        let p = dx as f32 / (bar_w - 1) as f32;
        let c = point_colour(p, p > g.threshold, g.threshold);
        canvas.fill_rect(bar_x + dx, PAD_PX, 1, CELL_PX - 2, c);
    }
    canvas.text(bar_x + bar_w + 4, PAD_PX, "1", TEXT_SCALE, MUTED, false);
    let max_chars = (w - 2 * PAD_PX) / CELL_PX;
    let mut lines = langshape_preview::text::wrap(&format!("\"{query}\""), max_chars);
    if lines.len() > CAPTION_LINES - 1 {
        lines.truncate(CAPTION_LINES - 1);
        if let Some(last) = lines.last_mut() {
            let keep: String = last.chars().take(max_chars.saturating_sub(3)).collect();
            *last = format!("{keep}...");
        }
    }
    for line in &lines {
        canvas.text(PAD_PX, y, line, TEXT_SCALE, INK, true);
        y += LINE_PX;
    }
    Ok(encode_png(&canvas)?)
}
