//! Pinhole cameras in the OpenCV frame (x right, y down, z forward) looking at an object, and
//! the viewport that maps a camera's image pixels onto the preview panel.

use langshape_geometry::frames::Pose;
use nalgebra::{Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Points closer to the camera than this are behind it for drawing purposes (segments are
/// clipped here so a gripper box crossing the image plane cannot blow up the projection).
pub const NEAR_M: f64 = 1e-3;

/// Pinhole intrinsics in pixels (OpenCV convention).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeIntrinsics {
    /// Image width.
    pub width_px: u32,
    /// Image height.
    pub height_px: u32,
    /// Focal length along x.
    pub fx_px: f64,
    /// Focal length along y.
    pub fy_px: f64,
    /// Principal point x.
    pub cx_px: f64,
    /// Principal point y.
    pub cy_px: f64,
}

impl Default for PinholeIntrinsics {
    /// The render stage's RealSense-like 640x480 camera, reused for the automatic view so
    /// both kinds of preview have the same perspective strength.
    fn default() -> Self {
        Self {
            width_px: 640,
            height_px: 480,
            fx_px: 615.0,
            fy_px: 615.0,
            cx_px: 319.5,
            cy_px: 239.5,
        }
    }
}

/// A camera placed relative to the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Pose of the object in the camera frame (OpenCV: x right, y down, z forward).
    pub camera_from_object: Pose,
    /// The camera's pinhole model.
    pub intrinsics: PinholeIntrinsics,
}

impl Camera {
    /// The camera of a recorded partial view: object and camera poses in the world (table)
    /// frame, as the `clouds` table stores them.
    pub fn from_recorded(
        world_from_object: &Pose,
        world_from_camera: &Pose,
        intrinsics: PinholeIntrinsics,
    ) -> Self {
        Self {
            camera_from_object: world_from_camera.inverse() * world_from_object,
            intrinsics,
        }
    }

    /// A 3/4 view of an object-frame box for the full cloud (which has no recorded camera):
    /// ShapeNet v2 objects stand with +y up, so the camera sits 40 degrees round and 28
    /// degrees above the box centre, far enough for the bounding sphere to fit the image.
    pub fn three_quarter(bbox_min_m: [f64; 3], bbox_max_m: [f64; 3]) -> Self {
        let intrinsics = PinholeIntrinsics::default();
        let min = Vector3::from(bbox_min_m);
        let max = Vector3::from(bbox_max_m);
        let centre = 0.5 * (min + max);
        let radius_m = (0.5 * (max - min).norm()).max(1e-3);
        let (azimuth, elevation) = (40f64.to_radians(), 28f64.to_radians());
        let eye_dir = Vector3::new(
            azimuth.sin() * elevation.cos(),
            elevation.sin(),
            azimuth.cos() * elevation.cos(),
        );
        let half_fov = (0.5 * f64::from(intrinsics.height_px) / intrinsics.fy_px).atan();
        let distance_m = 1.1 * radius_m / half_fov.sin();
        let eye = centre + distance_m * eye_dir;
        let forward = -eye_dir;
        let up = Vector3::y();
        let right = forward.cross(&up).normalize();
        let down = forward.cross(&right);
        let object_from_camera = Pose::from_parts(
            Translation3::from(eye),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[
                right, down, forward,
            ])),
        );
        Self {
            camera_from_object: object_from_camera.inverse(),
            intrinsics,
        }
    }

    /// An object-frame point in the camera frame.
    pub fn to_camera(&self, p_object: &Point3<f64>) -> Point3<f64> {
        self.camera_from_object * p_object
    }

    /// Image pixel of a camera-frame point; `None` behind the near plane.
    pub fn project_camera(&self, p_camera: &Point3<f64>) -> Option<[f64; 2]> {
        if p_camera.z <= NEAR_M {
            return None;
        }
        let k = &self.intrinsics;
        Some([
            k.fx_px * p_camera.x / p_camera.z + k.cx_px,
            k.fy_px * p_camera.y / p_camera.z + k.cy_px,
        ])
    }

    /// Image pixel and depth (m, along the optical axis) of an object-frame point.
    pub fn project(&self, p_object: &Point3<f64>) -> Option<([f64; 2], f64)> {
        let c = self.to_camera(p_object);
        self.project_camera(&c).map(|uv| (uv, c.z))
    }
}

/// Clips a camera-frame segment to the part in front of the near plane.
pub fn clip_to_near(a: Point3<f64>, b: Point3<f64>) -> Option<(Point3<f64>, Point3<f64>)> {
    match (a.z > NEAR_M, b.z > NEAR_M) {
        (true, true) => Some((a, b)),
        (false, false) => None,
        (a_in, _) => {
            let t = (NEAR_M - a.z) / (b.z - a.z);
            let mid = a + t * (b - a);
            if a_in { Some((a, mid)) } else { Some((mid, b)) }
        }
    }
}

/// Uniform scale and offset from a camera's image pixels to panel pixels: the preview crops
/// the recorded image to what matters (the object fills only part of a 640x480 view).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Viewport {
    /// Panel pixels per image pixel.
    pub scale: f64,
    /// Panel position of image pixel (0, 0).
    pub offset_px: [f64; 2],
}

impl Viewport {
    /// Fits the image-pixel box `[min_px, max_px]` centred into a `width_px` x `height_px`
    /// panel, leaving `margin_frac` of the panel free on every side.
    pub fn fit(
        min_px: [f64; 2],
        max_px: [f64; 2],
        width_px: f64,
        height_px: f64,
        margin_frac: f64,
    ) -> Self {
        let span = [
            (max_px[0] - min_px[0]).max(1e-6),
            (max_px[1] - min_px[1]).max(1e-6),
        ];
        let free = 1.0 - 2.0 * margin_frac;
        let scale = (free * width_px / span[0]).min(free * height_px / span[1]);
        let centre = [0.5 * (min_px[0] + max_px[0]), 0.5 * (min_px[1] + max_px[1])];
        Self {
            scale,
            offset_px: [
                0.5 * width_px - scale * centre[0],
                0.5 * height_px - scale * centre[1],
            ],
        }
    }

    /// The panel pixel of an image pixel.
    pub fn apply(&self, uv_px: [f64; 2]) -> [f64; 2] {
        [
            self.scale * uv_px[0] + self.offset_px[0],
            self.scale * uv_px[1] + self.offset_px[1],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_known_point_lands_on_the_expected_pixel() {
        // Camera 1 m above the world origin looking straight down (OpenCV: z forward = -z
        // world, x right = +x world, y down = -y world), object at the origin.
        let world_from_camera = Pose::from_parts(
            Translation3::new(0.0, 0.0, 1.0),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[
                Vector3::x(),
                -Vector3::y(),
                -Vector3::z(),
            ])),
        );
        let cam = Camera::from_recorded(
            &Pose::identity(),
            &world_from_camera,
            PinholeIntrinsics::default(),
        );
        // 0.1 m along +x at 1 m depth: fx * 0.1 right of the principal point.
        let (uv, depth) = cam.project(&Point3::new(0.1, 0.0, 0.0)).unwrap();
        assert!((uv[0] - (319.5 + 61.5)).abs() < 1e-9, "{uv:?}");
        assert!((uv[1] - 239.5).abs() < 1e-9);
        assert!((depth - 1.0).abs() < 1e-12);
        // +y world is up in the image (smaller v).
        let (uv, _) = cam.project(&Point3::new(0.0, 0.2, 0.0)).unwrap();
        assert!((uv[1] - (239.5 - 123.0)).abs() < 1e-9);
        // Behind the camera: nothing.
        assert!(cam.project(&Point3::new(0.0, 0.0, 2.0)).is_none());
    }

    #[test]
    fn three_quarter_view_sees_the_box_centre_in_the_middle_from_above() {
        let cam = Camera::three_quarter([-0.1, 0.0, -0.05], [0.1, 0.2, 0.05]);
        let (uv, depth) = cam.project(&Point3::new(0.0, 0.1, 0.0)).unwrap();
        assert!((uv[0] - 319.5).abs() < 1e-6 && (uv[1] - 239.5).abs() < 1e-6);
        assert!(depth > 0.2);
        // The top of the box is higher in the image than its bottom (+y object is up).
        let top = cam.project(&Point3::new(0.0, 0.2, 0.0)).unwrap().0;
        let bottom = cam.project(&Point3::new(0.0, 0.0, 0.0)).unwrap().0;
        assert!(top[1] < bottom[1]);
        // Every corner is inside the image.
        for i in 0..8 {
            let p = Point3::new(
                if i & 1 == 0 { -0.1 } else { 0.1 },
                if i & 2 == 0 { 0.0 } else { 0.2 },
                if i & 4 == 0 { -0.05 } else { 0.05 },
            );
            let uv = cam.project(&p).unwrap().0;
            assert!(uv[0] > 0.0 && uv[0] < 640.0 && uv[1] > 0.0 && uv[1] < 480.0);
        }
    }

    #[test]
    fn viewport_centres_and_fits_the_box() {
        let v = Viewport::fit([100.0, 100.0], [300.0, 200.0], 400.0, 400.0, 0.0);
        assert_eq!(v.apply([200.0, 150.0]), [200.0, 200.0]);
        assert!((v.apply([100.0, 150.0])[0] - 0.0).abs() < 1e-9);
        assert!((v.apply([300.0, 150.0])[0] - 400.0).abs() < 1e-9);
    }

    #[test]
    fn segments_are_clipped_at_the_near_plane() {
        let (a, b) = clip_to_near(Point3::new(0.0, 0.0, -1.0), Point3::new(0.0, 0.0, 1.0)).unwrap();
        assert!((a.z - NEAR_M).abs() < 1e-12 && b.z == 1.0);
        assert!(clip_to_near(Point3::new(0.0, 0.0, -1.0), Point3::new(1.0, 0.0, -2.0)).is_none());
    }
}
