//! The picture panel: the cloud as shaded, part-coloured splats seen by the scene's camera,
//! the table under a placed object and the grasps as gripper outlines, drawn into a
//! supersampled [`Frame`].

use langshape_geometry::frames::Pose;
use nalgebra::{Point3, Vector3};

use crate::camera::{self, Camera, Viewport};
use crate::raster::{self, Frame};
use crate::{PART_PALETTE, PreviewError, Scene, TABLE_GRID_M, UNKNOWN_PART, glyph_colour};

/// Background gradient of the panel, top to bottom.
const PANEL_TOP: [u8; 3] = [250, 250, 248];
const PANEL_BOTTOM: [u8; 3] = [226, 228, 232];
/// Gripper outline half width in output pixels, and the opacity of its hidden parts.
const LINE_HALF_WIDTH_PX: f64 = 1.0;
const HIDDEN_ALPHA: u8 = 80;
/// The palm is drawn only this deep behind the finger roots, with a stem along the approach:
/// the full 12.5 cm hand box of each grasp would bury the object under outlines.
const PALM_DRAWN_DEPTH_M: f64 = 0.012;
const STEM_LENGTH_M: f64 = 0.035;
/// How far the table shows around the object.
const TABLE_MARGIN_M: f64 = 0.12;

/// The cloud and the grasps, supersampled `ss` times along each axis.
pub(crate) fn draw_panel(
    scene: &Scene,
    ss: usize,
    panel_w_px: usize,
    panel_h_px: usize,
) -> Result<Frame, PreviewError> {
    let extent = VisibleExtent::of(scene)?;
    let vp = fit_viewport(scene, &extent, panel_w_px, panel_h_px);
    let vp_ss = Viewport {
        scale: vp.scale * ss as f64,
        offset_px: [vp.offset_px[0] * ss as f64, vp.offset_px[1] * ss as f64],
    };
    let radius_px = splat_radius_px(scene, &extent, vp.scale);

    let mut frame = Frame::new(panel_w_px * ss, panel_h_px * ss, PANEL_TOP, PANEL_BOTTOM);
    if let Some(world_from_object) = &scene.world_from_object {
        draw_table(
            &mut frame,
            &scene.camera,
            &vp_ss,
            world_from_object,
            scene.points_object_m,
        );
    }
    draw_points(&mut frame, scene, &vp_ss, &extent, radius_px, ss);
    draw_grasps(&mut frame, scene, &vp_ss, ss);
    Ok(frame)
}

/// An object-frame cloud point in f64.
fn point_object_m(p: &[f32; 3]) -> Point3<f64> {
    Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
}

/// Grows the image-pixel box `[min_px, max_px]` to contain `uv`.
fn grow_px(min_px: &mut [f64; 2], max_px: &mut [f64; 2], uv: [f64; 2]) {
    for k in 0..2 {
        min_px[k] = min_px[k].min(uv[k]);
        max_px[k] = max_px[k].max(uv[k]);
    }
}

/// Image extent and depth range of the cloud's points in front of the camera.
struct VisibleExtent {
    /// Image-pixel box of the visible points (camera pixels, before the viewport).
    min_px: [f64; 2],
    max_px: [f64; 2],
    /// Nearest and farthest camera depth of a visible point, and the sum of their depths, m.
    z_min_m: f64,
    z_max_m: f64,
    z_sum_m: f64,
    /// Points in front of the camera (at least one).
    visible: usize,
}

impl VisibleExtent {
    /// One pass over the cloud; fails when no point is in front of the camera.
    fn of(scene: &Scene) -> Result<Self, PreviewError> {
        let mut min_px = [f64::INFINITY; 2];
        let mut max_px = [f64::NEG_INFINITY; 2];
        let (mut z_min, mut z_max, mut z_sum, mut visible) = (f64::INFINITY, 0.0f64, 0.0, 0usize);
        for p in scene.points_object_m {
            if let Some((uv, z)) = scene.camera.project(&point_object_m(p)) {
                grow_px(&mut min_px, &mut max_px, uv);
                z_min = z_min.min(z);
                z_max = z_max.max(z);
                z_sum += z;
                visible += 1;
            }
        }
        if visible == 0 {
            return Err(PreviewError::NothingVisible);
        }
        Ok(Self {
            min_px,
            max_px,
            z_min_m: z_min,
            z_max_m: z_max,
            z_sum_m: z_sum,
            visible,
        })
    }
}

/// The viewport that fits the visible points and the grasps' fingers into the panel.
fn fit_viewport(
    scene: &Scene,
    extent: &VisibleExtent,
    panel_w_px: usize,
    panel_h_px: usize,
) -> Viewport {
    let cam = &scene.camera;
    let (mut min_px, mut max_px) = (extent.min_px, extent.max_px);
    // The fingers belong in the picture too (the palm may run off the edge: it is long and
    // would shrink the object).
    for g in &scene.grasps {
        let camera_from_grasp = cam.camera_from_object * g.object_from_grasp;
        for b in &scene.gripper.boxes(g.open_width_m)[..2] {
            for c in b.corners_grasp() {
                if let Some(uv) = cam.project_camera(&(camera_from_grasp * c)) {
                    grow_px(&mut min_px, &mut max_px, uv);
                }
            }
        }
    }
    Viewport::fit(min_px, max_px, panel_w_px as f64, panel_h_px as f64, 0.06)
}

/// Splat radius in panel pixels (before supersampling) for a point at the mean depth.
///
/// Splat size from the point density over the object's silhouette (a coarse occupancy grid
/// of the projected points), counting only points facing the camera: dense enough to read as
/// a surface, small enough to keep edges.
fn splat_radius_px(scene: &Scene, extent: &VisibleExtent, vp_scale: f64) -> f64 {
    const GRID: usize = 48;
    let cam = &scene.camera;
    let (pts_min_px, pts_max_px) = (extent.min_px, extent.max_px);
    let mut occupied = [[false; GRID]; GRID];
    let mut facing = 0usize;
    let rot = cam.camera_from_object.rotation;
    let span = [
        (pts_max_px[0] - pts_min_px[0]).max(1e-9),
        (pts_max_px[1] - pts_min_px[1]).max(1e-9),
    ];
    for (i, p) in scene.points_object_m.iter().enumerate() {
        let p = point_object_m(p);
        let Some((uv, z)) = cam.project(&p) else {
            continue;
        };
        let gx = (((uv[0] - pts_min_px[0]) / span[0]) * GRID as f64) as usize;
        let gy = (((uv[1] - pts_min_px[1]) / span[1]) * GRID as f64) as usize;
        occupied[gy.min(GRID - 1)][gx.min(GRID - 1)] = true;
        let faces_camera = scene.normals_object.get(i).is_none_or(|nrm| {
            let n = rot * Vector3::new(f64::from(nrm[0]), f64::from(nrm[1]), f64::from(nrm[2]));
            // Facing: the normal points back towards the camera centre.
            n.dot(&(rot * p.coords + cam.camera_from_object.translation.vector)) < 0.0 || z <= 0.0
        });
        facing += usize::from(faces_camera);
    }
    let cells = occupied.iter().flatten().filter(|&&o| o).count().max(1);
    let silhouette_px =
        cells as f64 / (GRID * GRID) as f64 * span[0] * span[1] * vp_scale * vp_scale;
    (1.35 * (silhouette_px / facing.max(1) as f64).sqrt()).clamp(1.2, 8.0)
}

/// Splats every visible point in its part's colour, lit from a fixed camera-frame light and
/// darkened with depth; nearer points get bigger splats.
fn draw_points(
    frame: &mut Frame,
    scene: &Scene,
    vp_ss: &Viewport,
    extent: &VisibleExtent,
    radius_px: f64,
    ss: usize,
) {
    let cam = &scene.camera;
    let rot = cam.camera_from_object.rotation;
    let z_mean = extent.z_sum_m / extent.visible as f64;
    let z_span = (extent.z_max_m - extent.z_min_m).max(1e-6);
    // Label -> colour table, so the per-point loop does no search or allocation.
    let mut colour_of = [UNKNOWN_PART; 256];
    for (i, p) in scene.parts.iter().enumerate() {
        colour_of[p.label as usize] = PART_PALETTE[i % PART_PALETTE.len()];
    }
    let light_camera = Vector3::new(-0.35, -0.6, -0.72).normalize();
    for (i, p) in scene.points_object_m.iter().enumerate() {
        let Some((uv, z)) = cam.project(&point_object_m(p)) else {
            continue;
        };
        let depth_t = (z - extent.z_min_m) / z_span;
        let lit = match scene.normals_object.get(i) {
            Some(nrm) => {
                let mut n_cam =
                    rot * Vector3::new(f64::from(nrm[0]), f64::from(nrm[1]), f64::from(nrm[2]));
                // Face the camera: a normal pointing away belongs to a surface seen from
                // behind (thin parts), which should look lit the same way.
                if n_cam.z > 0.0 {
                    n_cam = -n_cam;
                }
                0.68 + 0.32 * n_cam.dot(&light_camera).max(0.0)
            }
            None => 1.0,
        };
        let shade = (lit * (1.0 - 0.22 * depth_t)) as f32;
        let colour = raster::scale(colour_of[scene.labels[i] as usize], shade);
        let r = radius_px * (z_mean / z).clamp(0.5, 2.0) * ss as f64;
        frame.splat(vp_ss.apply(uv), r, z as f32, colour);
    }
}

/// Outlines each grasp's fingers, palm front and approach stem in its outcome's colour, in
/// order (later on top); hidden parts are drawn faint.
fn draw_grasps(frame: &mut Frame, scene: &Scene, vp_ss: &Viewport, ss: usize) {
    let cam = &scene.camera;
    for g in &scene.grasps {
        let camera_from_grasp = cam.camera_from_object * g.object_from_grasp;
        let colour = glyph_colour(scene, g);
        let [left, right, palm] = scene.gripper.boxes(g.open_width_m);
        let palm = front_of_palm(&palm);
        let mut segment = |a: Point3<f64>, b: Point3<f64>| {
            let Some((a, b)) = camera::clip_to_near(camera_from_grasp * a, camera_from_grasp * b)
            else {
                return;
            };
            let (Some(ua), Some(ub)) = (cam.project_camera(&a), cam.project_camera(&b)) else {
                return;
            };
            frame.stroke(
                vp_ss.apply(ua),
                vp_ss.apply(ub),
                [a.z, b.z],
                LINE_HALF_WIDTH_PX * ss as f64,
                colour,
                HIDDEN_ALPHA,
            );
        };
        for b in [left, right, palm] {
            let corners = b.corners_grasp();
            for (i, j) in BOX_EDGES {
                segment(corners[i], corners[j]);
            }
        }
        let back_x = palm.grasp_from_box.translation.vector.x - palm.half_extents_m[0];
        segment(
            Point3::new(back_x, 0.0, 0.0),
            Point3::new(back_x - STEM_LENGTH_M, 0.0, 0.0),
        );
    }
}

/// The front slice of the palm box (at the finger roots), `PALM_DRAWN_DEPTH_M` deep.
fn front_of_palm(
    palm: &langshape_geometry::gripper::GripperBox,
) -> langshape_geometry::gripper::GripperBox {
    let mut out = *palm;
    let depth_m = PALM_DRAWN_DEPTH_M.min(2.0 * palm.half_extents_m[0]);
    let front_x = palm.grasp_from_box.translation.vector.x + palm.half_extents_m[0];
    out.half_extents_m[0] = 0.5 * depth_m;
    out.grasp_from_box.translation.vector.x = front_x - 0.5 * depth_m;
    out
}

/// The table top (world z = 0) under a placed object, ray-cast per pixel: a light surface
/// with a 5 cm grid that fades out around the object, written into the depth buffer so that
/// splats and gripper outlines below the table top are hidden by it.
fn draw_table(
    frame: &mut Frame,
    cam: &Camera,
    vp_ss: &Viewport,
    world_from_object: &Pose,
    points_object_m: &[[f32; 3]],
) {
    // The object's footprint: centre and radius of its points in the table plane.
    let (mut cx, mut cy, mut n) = (0.0, 0.0, 0.0);
    for p in points_object_m {
        let w = world_from_object * point_object_m(p);
        cx += w.x;
        cy += w.y;
        n += 1.0;
    }
    if n == 0.0 {
        return;
    }
    let centre = [cx / n, cy / n];
    let mut radius_m: f64 = 0.0;
    for p in points_object_m {
        let w = world_from_object * point_object_m(p);
        radius_m = radius_m.max(((w.x - centre[0]).powi(2) + (w.y - centre[1]).powi(2)).sqrt());
    }
    let world_from_camera = world_from_object * cam.camera_from_object.inverse();
    let origin = world_from_camera.translation.vector;
    let r = world_from_camera.rotation;
    let k = &cam.intrinsics;
    let (inner_m, outer_m) = (radius_m + 0.5 * TABLE_MARGIN_M, radius_m + TABLE_MARGIN_M);
    let table = [232u8, 226, 214];
    let grid = [204u8, 196, 182];
    for py in 0..frame.height_px {
        let v = ((py as f64 + 0.5) - vp_ss.offset_px[1]) / vp_ss.scale;
        for px in 0..frame.width_px {
            let u = ((px as f64 + 0.5) - vp_ss.offset_px[0]) / vp_ss.scale;
            let d_world = r * Vector3::new((u - k.cx_px) / k.fx_px, (v - k.cy_px) / k.fy_px, 1.0);
            if d_world.z.abs() < 1e-9 {
                continue;
            }
            // d has unit z in the camera frame, so t is the camera depth of the hit.
            let t = -origin.z / d_world.z;
            if t <= 0.0 {
                continue;
            }
            let hit = origin + t * d_world;
            let dist_m = ((hit.x - centre[0]).powi(2) + (hit.y - centre[1]).powi(2)).sqrt();
            if dist_m >= outer_m {
                continue;
            }
            let fade = (((outer_m - dist_m) / (outer_m - inner_m)).min(1.0)) as f32;
            let line_m = 0.0012;
            let on_grid = |x: f64| {
                let f = (x / TABLE_GRID_M).rem_euclid(1.0) * TABLE_GRID_M;
                f < line_m || f > TABLE_GRID_M - line_m
            };
            let c = if on_grid(hit.x - centre[0]) || on_grid(hit.y - centre[1]) {
                grid
            } else {
                table
            };
            let i = py * frame.width_px + px;
            frame.rgb[i] = raster::mix(frame.rgb[i], c, fade);
            frame.depth_m[i] = t as f32;
        }
    }
}

/// The 12 edges of a box whose corner `i` has bit k set for +half extent along axis k.
const BOX_EDGES: [(usize, usize); 12] = [
    (0, 1),
    (2, 3),
    (4, 5),
    (6, 7),
    (0, 2),
    (1, 3),
    (4, 6),
    (5, 7),
    (0, 4),
    (1, 5),
    (2, 6),
    (3, 7),
];
