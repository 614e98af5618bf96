//! Dataset previews: a small software rasteriser that draws one observation of an object as
//! part-coloured, shaded point splats seen by its camera, the grasps as gripper outlines
//! (green success, red failure), a legend of the parts and an instruction caption, as PNG.
//!
//! Pure: it takes points, poses and strings and knows nothing of build folders or Parquet.

#![warn(missing_docs)]

pub mod camera;
mod panel;
pub mod raster;
pub mod text;

use langshape_geometry::frames::Pose;
use langshape_geometry::gripper::GripperConfig;

pub use camera::{Camera, PinholeIntrinsics, Viewport};
pub use text::Canvas;

use panel::draw_panel;

/// A preview that cannot be drawn or encoded.
#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    /// The cloud has no points.
    #[error("the cloud has no points")]
    EmptyCloud,
    /// A per-point slice does not have one entry per point.
    #[error("the cloud has {points} points but {got} {what}")]
    LengthMismatch {
        /// Which slice (`labels`, `normals`).
        what: &'static str,
        /// Entries it has.
        got: usize,
        /// Points in the cloud.
        points: usize,
    },
    /// The requested image width, px, is outside 480..=4096.
    #[error("image width {0} px is outside 480..=4096")]
    BadWidth(u32),
    /// Every point is behind the camera's near plane.
    #[error("no point of the cloud is in front of the camera")]
    NothingVisible,
    /// The PNG encoder failed.
    #[error("cannot encode the PNG: {0}")]
    Png(#[from] png::EncodingError),
}

/// The MuJoCo label of a grasp, as far as the preview cares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Outcome {
    /// The grasp was tried and the object was not held.
    Failure,
    /// No trial result (the label stage has not run for it).
    Unlabelled,
    /// The grasp was tried and held the object.
    Success,
}

/// One grasp to draw: its pose in the object frame and the jaw opening it was sampled with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspGlyph {
    /// Grasp pose in the object frame (x approach, y closing axis), m.
    pub object_from_grasp: Pose,
    /// Jaw opening the fingers are drawn at, m.
    pub open_width_m: f64,
    /// Its label, which picks the outline colour.
    pub outcome: Outcome,
    /// Its robust success probability, when it has one: the outline colour instead, with
    /// [`Scene::colour_by_robust`].
    pub robust_probability: Option<f64>,
}

/// A part in the legend; its colour is its position in `Scene::parts`.
#[derive(Debug, Clone, PartialEq)]
pub struct LegendPart {
    /// Global part label (0..49), as in the cloud's per-point labels.
    pub label: u8,
    /// Part name shown in the legend.
    pub name: String,
}

/// How many grasps of each outcome exist (the drawn ones are a sample of these).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GraspTotals {
    /// Grasps labelled a success.
    pub success: usize,
    /// Grasps labelled a failure.
    pub failure: usize,
    /// Grasps without a label.
    pub unlabelled: usize,
}

/// The instruction shown under the picture.
#[derive(Debug, Clone, PartialEq)]
pub struct Caption {
    /// What the sentence is (mode, kind, the part it is about).
    pub heading: String,
    /// The sentence, shown quoted.
    pub text: String,
    /// The part the sentence is about: its legend swatch leads the heading.
    pub part_label: Option<u8>,
}

/// Everything one preview shows.
#[derive(Debug, Clone)]
pub struct Scene<'a> {
    /// First line of the title bar (category and object id).
    pub title: String,
    /// Second line of the title bar (which observation).
    pub subtitle: String,
    /// Object frame, m.
    pub points_object_m: &'a [[f32; 3]],
    /// Unit normals in the object frame, one per point, or empty (depth shading only).
    pub normals_object: &'a [[f32; 3]],
    /// Global part label of each point.
    pub labels: &'a [u8],
    /// The camera the cloud is drawn from.
    pub camera: Camera,
    /// The placement of a partial view (table top at world z = 0): drawn as a table under
    /// the object. `None` for the full cloud, which floats.
    pub world_from_object: Option<Pose>,
    /// The legend, in colour order; points of other labels are drawn grey.
    pub parts: Vec<LegendPart>,
    /// Drawn in order, later on top.
    pub grasps: Vec<GraspGlyph>,
    /// Grasp counts the legend reports next to the drawn ones.
    pub grasp_totals: GraspTotals,
    /// A short note under the grasp legend (which grasps the totals count), or empty.
    pub grasp_note: String,
    /// Gripper dimensions the outlines are drawn with.
    pub gripper: GripperConfig,
    /// The instruction under the picture; `None` leaves the caption out.
    pub caption: Option<Caption>,
    /// Colour outlines by robust success probability (red 0 to green 1) where a grasp has
    /// one, rather than by the nominal outcome.
    pub colour_by_robust: bool,
}

/// Output size and quality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Style {
    /// Width of the whole image, pixels; the height follows from the layout.
    pub width_px: u32,
    /// Samples per pixel along each axis for anti-aliasing (1 = none).
    pub supersample: u32,
}

impl Default for Style {
    fn default() -> Self {
        Self {
            width_px: 1024,
            supersample: 3,
        }
    }
}

/// A fixed qualitative palette (Tableau-like) without greens and reds, which belong to the
/// grasp outcomes; part `i` of an object gets colour `i`.
pub const PART_PALETTE: [[u8; 3]; 6] = [
    [78, 121, 167],  // blue
    [242, 142, 43],  // orange
    [176, 122, 161], // purple
    [237, 201, 72],  // gold
    [156, 117, 95],  // brown
    [186, 176, 172], // warm grey
];
/// Points whose label is not in the legend.
pub const UNKNOWN_PART: [u8; 3] = [120, 120, 120];
/// Outline colour of a successful grasp.
pub const SUCCESS_COLOUR: [u8; 3] = [22, 170, 60];
/// Outline colour of a failed grasp.
pub const FAILURE_COLOUR: [u8; 3] = [222, 40, 36];
/// Outline colour of an unlabelled grasp.
pub const UNLABELLED_COLOUR: [u8; 3] = [70, 70, 70];

const TITLE_BG: [u8; 3] = [34, 38, 48];
const TITLE_FG: [u8; 3] = [250, 250, 250];
const SUBTITLE_FG: [u8; 3] = [176, 184, 198];
const SIDEBAR_BG: [u8; 3] = [255, 255, 255];
const RULE: [u8; 3] = [214, 216, 222];
const INK: [u8; 3] = [30, 32, 38];
const MUTED: [u8; 3] = [110, 116, 128];

/// Text scale: the 8x8 font drawn 2x (16 px cells).
const TEXT_SCALE: usize = 2;
const CELL_PX: usize = text::GLYPH_PX * TEXT_SCALE;
const LINE_PX: usize = CELL_PX + 8;
const PAD_PX: usize = 16;
const TITLE_H_PX: usize = 2 * PAD_PX + CELL_PX + LINE_PX;
const SIDEBAR_W_PX: usize = 300;
/// Table grid spacing: drawn in the panel, and named in the sidebar as the scale.
const TABLE_GRID_M: f64 = 0.05;

/// The colour of each part label (by its place in the legend).
pub fn part_colour(parts: &[LegendPart], label: u8) -> [u8; 3] {
    parts
        .iter()
        .position(|p| p.label == label)
        .map_or(UNKNOWN_PART, |i| PART_PALETTE[i % PART_PALETTE.len()])
}

/// Outline colour of a grasp with robust success probability `p` in [0, 1]: the failure red
/// through amber to the success green.
pub fn robust_colour(p: f64) -> [u8; 3] {
    const AMBER: [u8; 3] = [230, 160, 20];
    let p = if p.is_finite() {
        p.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (a, b, t) = if p < 0.5 {
        (FAILURE_COLOUR, AMBER, p * 2.0)
    } else {
        (AMBER, SUCCESS_COLOUR, p * 2.0 - 1.0)
    };
    let mix = |i: usize| (f64::from(a[i]) + (f64::from(b[i]) - f64::from(a[i])) * t).round() as u8;
    [mix(0), mix(1), mix(2)]
}

/// The colour a grasp is outlined in.
pub fn glyph_colour(scene: &Scene, g: &GraspGlyph) -> [u8; 3] {
    match g.robust_probability {
        Some(p) if scene.colour_by_robust => robust_colour(p),
        _ => outcome_colour(g.outcome),
    }
}

/// The outline colour of a grasp outcome.
pub fn outcome_colour(o: Outcome) -> [u8; 3] {
    match o {
        Outcome::Success => SUCCESS_COLOUR,
        Outcome::Failure => FAILURE_COLOUR,
        Outcome::Unlabelled => UNLABELLED_COLOUR,
    }
}

/// Up to `max` indices of `outcomes`, balanced between the outcomes present (round robin over
/// the classes while each has candidates left) and spread evenly over each class's list, so
/// a part-ordered list contributes from every part. Ordered failures first, successes last
/// (drawn on top).
pub fn select_balanced(outcomes: &[Outcome], max: usize) -> Vec<usize> {
    let classes = [Outcome::Failure, Outcome::Unlabelled, Outcome::Success];
    let members: Vec<Vec<usize>> = classes
        .iter()
        .map(|c| (0..outcomes.len()).filter(|&i| outcomes[i] == *c).collect())
        .collect();
    let mut quota = [0usize; 3];
    let mut left = max;
    while left > 0 {
        let mut gave = false;
        // Successes first in the round robin, so an odd budget favours them.
        for k in [2, 0, 1] {
            if left > 0 && quota[k] < members[k].len() {
                quota[k] += 1;
                left -= 1;
                gave = true;
            }
        }
        if !gave {
            break;
        }
    }
    let mut out = Vec::with_capacity(max.min(outcomes.len()));
    for (k, m) in members.iter().enumerate() {
        let q = quota[k];
        for j in 0..q {
            out.push(m[(2 * j + 1) * m.len() / (2 * q)]);
        }
    }
    out
}

/// Draws the preview.
pub fn render(scene: &Scene, style: &Style) -> Result<Canvas, PreviewError> {
    let n = scene.points_object_m.len();
    if n == 0 {
        return Err(PreviewError::EmptyCloud);
    }
    if scene.labels.len() != n {
        return Err(PreviewError::LengthMismatch {
            what: "labels",
            got: scene.labels.len(),
            points: n,
        });
    }
    if !scene.normals_object.is_empty() && scene.normals_object.len() != n {
        return Err(PreviewError::LengthMismatch {
            what: "normals",
            got: scene.normals_object.len(),
            points: n,
        });
    }
    if !(480..=4096).contains(&style.width_px) {
        return Err(PreviewError::BadWidth(style.width_px));
    }
    let width_px = style.width_px as usize;
    let panel_w_px = width_px - SIDEBAR_W_PX;
    let panel_h_px = panel_w_px * 4 / 5;
    let caption_lines = caption_lines(scene.caption.as_ref(), width_px);
    let caption_h_px = if caption_lines.is_empty() {
        0
    } else {
        2 * PAD_PX + caption_lines.len() * LINE_PX
    };
    let height_px = TITLE_H_PX + panel_h_px + caption_h_px;
    let mut canvas = Canvas::new(width_px, height_px, SIDEBAR_BG);

    // Supersampled buffers grow with the square of the factor: keep them near 12 M samples
    // (about 130 MB of colour, depth and ink) whatever the requested width.
    let budget = (12.0e6 / (panel_w_px * panel_h_px) as f64).sqrt().floor() as usize;
    let ss = (style.supersample.max(1) as usize).min(budget.max(1));
    let panel = draw_panel(scene, ss, panel_w_px, panel_h_px)?;
    panel.resolve(ss, &mut canvas, SIDEBAR_W_PX, TITLE_H_PX);
    draw_title(&mut canvas, scene);
    draw_sidebar(&mut canvas, scene, panel_h_px);
    draw_caption(&mut canvas, scene, &caption_lines, TITLE_H_PX + panel_h_px);
    Ok(canvas)
}

/// Draws and encodes in one call.
pub fn render_png(scene: &Scene, style: &Style) -> Result<Vec<u8>, PreviewError> {
    encode_png(&render(scene, style)?)
}

/// RGB8 PNG; the same canvas always gives the same bytes (fixed filter and compression, no
/// time or text chunks).
pub fn encode_png(canvas: &Canvas) -> Result<Vec<u8>, PreviewError> {
    let mut bytes = Vec::new();
    {
        let mut enc =
            png::Encoder::new(&mut bytes, canvas.width_px as u32, canvas.height_px as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::High);
        enc.set_filter(png::Filter::Adaptive);
        let mut w = enc.write_header()?;
        w.write_image_data(&canvas.rgb)?;
        w.finish()?;
    }
    Ok(bytes)
}

fn draw_title(canvas: &mut Canvas, scene: &Scene) {
    let w = canvas.width_px;
    canvas.fill_rect(0, 0, w, TITLE_H_PX, TITLE_BG);
    let max_chars = (w - 2 * PAD_PX) / CELL_PX;
    let title: String = scene.title.chars().take(max_chars).collect();
    let subtitle: String = scene.subtitle.chars().take(max_chars).collect();
    canvas.text(PAD_PX, PAD_PX, &title, TEXT_SCALE, TITLE_FG, true);
    canvas.text(
        PAD_PX,
        PAD_PX + LINE_PX,
        &subtitle,
        TEXT_SCALE,
        SUBTITLE_FG,
        false,
    );
}

fn draw_sidebar(canvas: &mut Canvas, scene: &Scene, panel_h_px: usize) {
    let top = TITLE_H_PX;
    canvas.fill_rect(0, top, SIDEBAR_W_PX, panel_h_px, SIDEBAR_BG);
    canvas.fill_rect(SIDEBAR_W_PX - 1, top, 1, panel_h_px, RULE);
    let right = SIDEBAR_W_PX - PAD_PX;
    let mut y = top + PAD_PX + 4;
    canvas.text(PAD_PX, y, "PARTS", TEXT_SCALE, MUTED, true);
    y += LINE_PX + 6;
    let n = scene.labels.len().max(1);
    let instructed = scene.caption.as_ref().and_then(|c| c.part_label);
    for (i, part) in scene.parts.iter().enumerate() {
        let colour = PART_PALETTE[i % PART_PALETTE.len()];
        canvas.fill_rect(
            PAD_PX,
            y - 1,
            CELL_PX + 2,
            CELL_PX + 2,
            raster::scale(colour, 0.8),
        );
        canvas.fill_rect(PAD_PX + 1, y, CELL_PX, CELL_PX, colour);
        let bold = instructed == Some(part.label);
        let name: String = part.name.chars().take(10).collect();
        canvas.text(PAD_PX + CELL_PX + 12, y + 1, &name, TEXT_SCALE, INK, bold);
        let count = scene.labels.iter().filter(|&&l| l == part.label).count();
        let pct = format!("{}%", (100 * count + n / 2) / n);
        canvas.text(
            right - text::text_width_px(&pct, TEXT_SCALE),
            y + 1,
            &pct,
            TEXT_SCALE,
            MUTED,
            false,
        );
        y += LINE_PX + 6;
    }
    y += 12;
    canvas.fill_rect(PAD_PX, y, SIDEBAR_W_PX - 2 * PAD_PX, 1, RULE);
    y += 16;
    canvas.text(PAD_PX, y, "GRASPS", TEXT_SCALE, MUTED, true);
    let hint = "shown/all";
    canvas.text(
        right - text::text_width_px(hint, 1),
        y + 5,
        hint,
        1,
        MUTED,
        false,
    );
    y += LINE_PX + 6;
    let t = scene.grasp_totals;
    let shown = |o: Outcome| scene.grasps.iter().filter(|g| g.outcome == o).count();
    let rows = [
        (Outcome::Success, "success", t.success),
        (Outcome::Failure, "failure", t.failure),
        (Outcome::Unlabelled, "no label", t.unlabelled),
    ];
    for (o, name, total) in rows {
        if total == 0 && o == Outcome::Unlabelled {
            continue;
        }
        let colour = outcome_colour(o);
        // A small gripper glyph: two fingers and a palm bar, as drawn in the panel.
        let (x0, y0) = (PAD_PX + 1, y + 1);
        canvas.fill_rect(x0, y0, 3, CELL_PX - 2, colour);
        canvas.fill_rect(x0 + CELL_PX - 3, y0, 3, CELL_PX - 2, colour);
        canvas.fill_rect(x0, y0 + CELL_PX - 5, CELL_PX, 3, colour);
        canvas.fill_rect(x0 + CELL_PX / 2 - 1, y0 + CELL_PX - 3, 3, 4, colour);
        canvas.text(PAD_PX + CELL_PX + 12, y + 1, name, TEXT_SCALE, INK, false);
        let count = format!("{}/{}", shown(o), total);
        canvas.text(
            right - text::text_width_px(&count, TEXT_SCALE),
            y + 1,
            &count,
            TEXT_SCALE,
            MUTED,
            false,
        );
        y += LINE_PX + 6;
    }
    if scene.colour_by_robust {
        // The outline colours are robust probabilities: a 0..1 ramp says which is which.
        let (x0, w) = (PAD_PX + 1, SIDEBAR_W_PX - 2 * PAD_PX - 2);
        for k in 0..w {
            let c = robust_colour(k as f64 / (w - 1).max(1) as f64);
            canvas.fill_rect(x0 + k, y + 2, 1, CELL_PX - 6, c);
        }
        y += LINE_PX;
        canvas.text(PAD_PX, y, "robust p 0", 1, MUTED, false);
        canvas.text(right - text::text_width_px("1", 1), y, "1", 1, MUTED, false);
        y += LINE_PX;
    }
    let max_chars = (SIDEBAR_W_PX - 2 * PAD_PX) / text::GLYPH_PX;
    for line in text::wrap(&scene.grasp_note, max_chars) {
        canvas.text(PAD_PX, y, &line, 1, MUTED, false);
        y += text::GLYPH_PX + 4;
    }
    if scene.world_from_object.is_some() {
        // The table grid doubles as the scale bar.
        y += 12;
        let note = format!("table grid: {:.0} cm squares", TABLE_GRID_M * 100.0);
        canvas.text(PAD_PX, y, &note, 1, MUTED, false);
    }
}

/// The caption as lines: the heading, then the sentence wrapped to the image width.
fn caption_lines(caption: Option<&Caption>, width_px: usize) -> Vec<(bool, String)> {
    let Some(c) = caption else {
        return Vec::new();
    };
    let max_chars = (width_px - 2 * PAD_PX) / CELL_PX;
    // The heading leaves room for the part swatch in front of its first line.
    let mut lines: Vec<(bool, String)> = text::wrap(&c.heading, max_chars.saturating_sub(2))
        .into_iter()
        .map(|l| (true, l))
        .collect();
    for l in text::wrap(&format!("\"{}\"", c.text), max_chars) {
        lines.push((false, l));
    }
    lines
}

fn draw_caption(canvas: &mut Canvas, scene: &Scene, lines: &[(bool, String)], top: usize) {
    if lines.is_empty() {
        return;
    }
    let w = canvas.width_px;
    canvas.fill_rect(0, top, w, 1, RULE);
    let mut y = top + PAD_PX;
    for (k, (heading, line)) in lines.iter().enumerate() {
        let mut x = PAD_PX;
        if *heading && k == 0 {
            if let Some(label) = scene.caption.as_ref().and_then(|c| c.part_label) {
                let colour = part_colour(&scene.parts, label);
                canvas.fill_rect(x, y, CELL_PX - 2, CELL_PX - 2, colour);
                x += CELL_PX + 6;
            }
            canvas.text(x, y, line, TEXT_SCALE, MUTED, false);
        } else if *heading {
            canvas.text(x + CELL_PX + 6, y, line, TEXT_SCALE, MUTED, false);
        } else {
            canvas.text(x, y, line, TEXT_SCALE, INK, true);
        }
        y += LINE_PX;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn scene_points() -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<u8>) {
        // A 10 cm sphere-ish shell: two parts split at y = 0.05.
        let mut pts = Vec::new();
        let mut nrm = Vec::new();
        let mut lab = Vec::new();
        for i in 0..40 {
            for j in 0..80 {
                let th = std::f32::consts::PI * (i as f32 + 0.5) / 40.0;
                let ph = 2.0 * std::f32::consts::PI * j as f32 / 80.0;
                let n = [th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin()];
                pts.push([0.05 * n[0], 0.05 + 0.05 * n[1], 0.05 * n[2]]);
                nrm.push(n);
                lab.push(if n[1] > 0.0 { 36 } else { 37 });
            }
        }
        (pts, nrm, lab)
    }

    fn scene<'a>(pts: &'a [[f32; 3]], nrm: &'a [[f32; 3]], lab: &'a [u8]) -> Scene<'a> {
        let grasp = |x: f64, o: Outcome| GraspGlyph {
            robust_probability: None,
            object_from_grasp: Pose::from_parts(
                Translation3::new(x, 0.05, 0.0),
                UnitQuaternion::identity(),
            ),
            open_width_m: 0.08,
            outcome: o,
        };
        Scene {
            title: "mug  03797390/test".into(),
            subtitle: "full cloud".into(),
            points_object_m: pts,
            normals_object: nrm,
            labels: lab,
            camera: Camera::three_quarter([-0.05, 0.0, -0.05], [0.05, 0.1, 0.05]),
            world_from_object: None,
            parts: vec![
                LegendPart {
                    label: 36,
                    name: "handle".into(),
                },
                LegendPart {
                    label: 37,
                    name: "body".into(),
                },
            ],
            grasps: vec![grasp(0.0, Outcome::Failure), grasp(0.01, Outcome::Success)],
            grasp_totals: GraspTotals {
                success: 1,
                failure: 1,
                unlabelled: 0,
            },
            grasp_note: String::new(),
            colour_by_robust: false,
            gripper: GripperConfig::default(),
            caption: Some(Caption {
                heading: "known_all, imperative: handle".into(),
                text: "Pick up the mug by its handle.".into(),
                part_label: Some(36),
            }),
        }
    }

    #[test]
    fn robust_colours_run_from_failure_red_to_success_green() {
        assert_eq!(robust_colour(0.0), FAILURE_COLOUR);
        assert_eq!(robust_colour(1.0), SUCCESS_COLOUR);
        assert_eq!(robust_colour(f64::NAN), FAILURE_COLOUR);
        assert_eq!(robust_colour(7.0), SUCCESS_COLOUR);
        // Green rises and red falls as the probability does.
        let g: Vec<[u8; 3]> = (0..=8).map(|k| robust_colour(f64::from(k) / 8.0)).collect();
        assert!(g.windows(2).all(|w| w[1][1] >= w[0][1]), "{g:?}");
        assert!(g[4..].windows(2).all(|w| w[1][0] <= w[0][0]), "{g:?}");
    }

    #[test]
    fn png_decodes_to_the_layout_size_with_part_and_grasp_colours() {
        let (p, n, l) = scene_points();
        let s = scene(&p, &n, &l);
        let style = Style {
            width_px: 640,
            supersample: 2,
        };
        let canvas = render(&s, &style).unwrap();
        let bytes = encode_png(&canvas).unwrap();
        let dec = png::Decoder::new(std::io::Cursor::new(bytes.clone()));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(
            (info.width as usize, info.height as usize),
            (640, canvas.height_px)
        );
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(&buf[..info.buffer_size()], &canvas.rgb[..]);
        let has = |c: [u8; 3]| canvas.rgb.chunks(3).any(|px| px == c);
        assert!(has(SUCCESS_COLOUR) && has(FAILURE_COLOUR));
        assert!(has(PART_PALETTE[0]) && has(PART_PALETTE[1]));
        // Same scene, same bytes.
        assert_eq!(render_png(&s, &style).unwrap(), bytes);
    }

    #[test]
    fn bad_inputs_are_refused() {
        let (p, n, l) = scene_points();
        let s = scene(&p, &n, &l[..10]);
        assert!(matches!(
            render(&s, &Style::default()),
            Err(PreviewError::LengthMismatch { what: "labels", .. })
        ));
        let s = scene(&[], &[], &[]);
        assert!(matches!(
            render(&s, &Style::default()),
            Err(PreviewError::EmptyCloud)
        ));
        let s = scene(&p, &n, &l);
        let style = Style {
            width_px: 100,
            supersample: 1,
        };
        assert!(matches!(
            render(&s, &style),
            Err(PreviewError::BadWidth(100))
        ));
    }

    #[test]
    fn selection_balances_outcomes_and_spreads_over_the_list() {
        use Outcome::*;
        let o = [
            Success, Success, Success, Success, Failure, Success, Failure, Success,
        ];
        let sel = select_balanced(&o, 4);
        assert_eq!(sel.len(), 4);
        assert_eq!(sel.iter().filter(|&&i| o[i] == Failure).count(), 2);
        // Failures first (drawn below), then successes.
        assert_eq!(&sel[..2], &[4, 6]);
        // Not enough failures: successes fill the budget.
        let sel = select_balanced(&o, 6);
        assert_eq!(sel.iter().filter(|&&i| o[i] == Success).count(), 4);
        assert_eq!(select_balanced(&o, 100).len(), o.len());
        assert!(select_balanced(&[], 5).is_empty());
    }
}
