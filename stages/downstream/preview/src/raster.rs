//! The supersampled frame: depth-tested disc splats for points, thick segments stamped as
//! discs into an ink layer (drawn over the cloud, faded where the cloud hides them), and a
//! box-filter downsample that anti-aliases both.

use crate::text::Canvas;

/// Colour, depth and line ink of a supersampled panel.
pub struct Frame {
    /// Width, supersampled pixels.
    pub width_px: usize,
    /// Height, supersampled pixels.
    pub height_px: usize,
    /// Colour of each pixel, row-major.
    pub rgb: Vec<[u8; 3]>,
    /// Camera depth of the nearest splat, m (infinity where none).
    pub depth_m: Vec<f32>,
    /// Line colour and opacity over the cloud.
    pub ink: Vec<[u8; 4]>,
}

/// Lines this far behind the cloud surface still count as in front: a gripper finger touches
/// the surface at its contact, and splats are discs, not the exact surface.
const LINE_DEPTH_TOLERANCE_M: f32 = 0.012;

impl Frame {
    /// A frame with a vertical background gradient from `top` to `bottom`.
    pub fn new(width_px: usize, height_px: usize, top: [u8; 3], bottom: [u8; 3]) -> Self {
        let mut rgb = vec![[0u8; 3]; width_px * height_px];
        for (y, row) in rgb.chunks_mut(width_px.max(1)).enumerate() {
            let t = y as f32 / height_px.max(2).saturating_sub(1) as f32;
            let c = mix(top, bottom, t);
            row.fill(c);
        }
        Self {
            width_px,
            height_px,
            rgb,
            depth_m: vec![f32::INFINITY; width_px * height_px],
            ink: vec![[0u8; 4]; width_px * height_px],
        }
    }

    /// A depth-tested disc of `radius_px` at `(cx, cy)`, shaded towards its rim so
    /// neighbouring splats read as a surface of round grains rather than flat paint.
    pub fn splat(&mut self, centre_px: [f64; 2], radius_px: f64, depth_m: f32, colour: [u8; 3]) {
        let r2 = radius_px * radius_px;
        let x0 = (centre_px[0] - radius_px).floor().max(0.0) as usize;
        let y0 = (centre_px[1] - radius_px).floor().max(0.0) as usize;
        let x1 = ((centre_px[0] + radius_px).ceil() as isize).min(self.width_px as isize - 1);
        let y1 = ((centre_px[1] + radius_px).ceil() as isize).min(self.height_px as isize - 1);
        if x1 < 0 || y1 < 0 {
            return;
        }
        for y in y0..=y1 as usize {
            let dy = y as f64 + 0.5 - centre_px[1];
            for x in x0..=x1 as usize {
                let dx = x as f64 + 0.5 - centre_px[0];
                let d2 = dx * dx + dy * dy;
                if d2 > r2 {
                    continue;
                }
                let i = y * self.width_px + x;
                if depth_m < self.depth_m[i] {
                    self.depth_m[i] = depth_m;
                    let rim = 1.0 - 0.15 * (d2 / r2.max(1e-9)) as f32;
                    self.rgb[i] = scale(colour, rim);
                }
            }
        }
    }

    /// A segment of half width `half_width_px` from `a` to `b` (depths in m at each end, for
    /// the occlusion test); `hidden_alpha` is the opacity of the parts behind the cloud.
    pub fn stroke(
        &mut self,
        a_px: [f64; 2],
        b_px: [f64; 2],
        depth_m: [f64; 2],
        half_width_px: f64,
        colour: [u8; 3],
        hidden_alpha: u8,
    ) {
        let len = ((b_px[0] - a_px[0]).powi(2) + (b_px[1] - a_px[1]).powi(2)).sqrt();
        // Stamps closer than half a radius apart leave no scallops on the edge.
        let steps = (len / (0.5 * half_width_px).max(0.25)).ceil().max(1.0) as usize;
        // 1/z is linear in screen space, so the stamps get perspective-correct depths.
        let inv = [1.0 / depth_m[0].max(1e-6), 1.0 / depth_m[1].max(1e-6)];
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let p = [
                a_px[0] + t * (b_px[0] - a_px[0]),
                a_px[1] + t * (b_px[1] - a_px[1]),
            ];
            let z = (1.0 / (inv[0] + t * (inv[1] - inv[0]))) as f32;
            self.stamp_ink(p, half_width_px, z, colour, hidden_alpha);
        }
    }

    fn stamp_ink(
        &mut self,
        centre_px: [f64; 2],
        radius_px: f64,
        depth_m: f32,
        colour: [u8; 3],
        hidden_alpha: u8,
    ) {
        let r2 = radius_px * radius_px;
        let x0 = (centre_px[0] - radius_px).floor().max(0.0) as usize;
        let y0 = (centre_px[1] - radius_px).floor().max(0.0) as usize;
        let x1 = ((centre_px[0] + radius_px).ceil() as isize).min(self.width_px as isize - 1);
        let y1 = ((centre_px[1] + radius_px).ceil() as isize).min(self.height_px as isize - 1);
        if x1 < 0 || y1 < 0 {
            return;
        }
        for y in y0..=y1 as usize {
            let dy = y as f64 + 0.5 - centre_px[1];
            for x in x0..=x1 as usize {
                let dx = x as f64 + 0.5 - centre_px[0];
                if dx * dx + dy * dy > r2 {
                    continue;
                }
                let i = y * self.width_px + x;
                let hidden = self.depth_m[i] + LINE_DEPTH_TOLERANCE_M < depth_m;
                let alpha = if hidden { hidden_alpha } else { 255 };
                // A visible stroke is never overwritten by a hidden one; otherwise the later
                // stroke wins, so the drawing order decides overlaps deterministically.
                if alpha >= self.ink[i][3] {
                    self.ink[i] = [colour[0], colour[1], colour[2], alpha];
                }
            }
        }
    }

    /// Composites the ink over the cloud and box-filters `factor` x `factor` blocks into
    /// `canvas` with the frame's top-left corner at `(x0, y0)` (clipped to the canvas).
    pub fn resolve(&self, factor: usize, canvas: &mut Canvas, x0: usize, y0: usize) {
        let f = factor.max(1);
        let (w, h) = (self.width_px / f, self.height_px / f);
        let n = (f * f) as u32;
        for oy in 0..h {
            for ox in 0..w {
                let mut acc = [0u32; 3];
                for sy in 0..f {
                    let row = (oy * f + sy) * self.width_px;
                    for sx in 0..f {
                        let i = row + ox * f + sx;
                        let ink = self.ink[i];
                        let c = if ink[3] > 0 {
                            mix(
                                self.rgb[i],
                                [ink[0], ink[1], ink[2]],
                                f32::from(ink[3]) / 255.0,
                            )
                        } else {
                            self.rgb[i]
                        };
                        for k in 0..3 {
                            acc[k] += u32::from(c[k]);
                        }
                    }
                }
                let avg = |k: usize| ((acc[k] + n / 2) / n) as u8;
                canvas.put(x0 + ox, y0 + oy, [avg(0), avg(1), avg(2)]);
            }
        }
    }
}

/// `a + t (b - a)` per channel.
pub fn mix(a: [u8; 3], b: [u8; 3], t: f32) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    let m = |x: u8, y: u8| (f32::from(x) + t * (f32::from(y) - f32::from(x))).round() as u8;
    [m(a[0], b[0]), m(a[1], b[1]), m(a[2], b[2])]
}

/// A colour multiplied by `s` (0..1 darkens).
pub fn scale(c: [u8; 3], s: f32) -> [u8; 3] {
    let m = |x: u8| (f32::from(x) * s).round().clamp(0.0, 255.0) as u8;
    [m(c[0]), m(c[1]), m(c[2])]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stroke_hits_both_endpoints_and_nothing_far_away() {
        let mut f = Frame::new(64, 48, [255; 3], [255; 3]);
        f.stroke([5.5, 7.5], [50.5, 40.5], [1.0, 1.0], 1.0, [0, 200, 0], 80);
        let at = |x: usize, y: usize| f.ink[y * 64 + x][3];
        assert_eq!(at(5, 7), 255);
        assert_eq!(at(50, 40), 255);
        // The midpoint, and nothing off the line.
        assert_eq!(at(28, 24), 255);
        assert_eq!(at(50, 7), 0);
        assert_eq!(at(5, 40), 0);
    }

    #[test]
    fn splats_keep_the_nearest_and_lines_behind_the_cloud_fade() {
        let mut f = Frame::new(32, 32, [255; 3], [255; 3]);
        f.splat([16.0, 16.0], 5.0, 2.0, [0, 0, 255]);
        f.splat([16.0, 16.0], 5.0, 1.0, [255, 0, 0]);
        f.splat([16.0, 16.0], 5.0, 3.0, [0, 255, 0]);
        let c = f.rgb[16 * 32 + 16];
        assert!(c[0] > 240 && c[1] == 0 && c[2] == 0, "{c:?}");
        assert!(f.depth_m[16 * 32 + 16] == 1.0);
        // A line 0.5 m behind the splat is faded; beside the splat it is opaque.
        f.stroke([2.5, 16.5], [29.5, 16.5], [1.5, 1.5], 0.6, [0, 0, 0], 60);
        assert_eq!(f.ink[16 * 32 + 16][3], 60);
        assert_eq!(f.ink[16 * 32 + 2][3], 255);
        let mut out = Canvas::new(16, 16, [0; 3]);
        f.resolve(2, &mut out, 0, 0);
        // Background stays white, the line darkens its row.
        assert_eq!(out.get(0, 0), Some([255, 255, 255]));
        assert!(out.get(1, 8).unwrap()[0] < 200);
    }
}
