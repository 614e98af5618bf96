//! Area-weighted sampling of points (with normals and face ids) on a mesh surface.

use nalgebra::{Point3, Vector3};

use crate::mesh::Mesh;
use crate::rng::Rng;

/// One point drawn on the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceSample {
    /// Point on the surface, in the mesh frame.
    pub point: Point3<f64>,
    /// Unit normal of the face it lies on (right-hand rule of the vertex order).
    pub normal: Vector3<f64>,
    /// Index of that face in the mesh.
    pub face: u32,
}

/// A cumulative area table over (a subset of) the faces of one mesh.
#[derive(Debug, Clone)]
pub struct SurfaceSampler<'m> {
    mesh: &'m Mesh,
    faces: Vec<u32>,
    cdf: Vec<f64>,
    total: f64,
}

impl<'m> SurfaceSampler<'m> {
    /// Samples over every face.
    pub fn new(mesh: &'m Mesh) -> Self {
        Self::over_faces(mesh, (0..mesh.triangles.len() as u32).collect())
    }

    /// Samples only over the listed faces (a part's surface).
    pub fn over_faces(mesh: &'m Mesh, faces: Vec<u32>) -> Self {
        let mut cdf = Vec::with_capacity(faces.len());
        let mut total = 0.0;
        for &f in &faces {
            total += mesh.triangle_area(mesh.triangles[f as usize]);
            cdf.push(total);
        }
        Self {
            mesh,
            faces,
            cdf,
            total,
        }
    }

    /// Total area of the faces sampled over.
    pub fn total_area(&self) -> f64 {
        self.total
    }

    /// Whether there is nothing to sample (no faces, or zero area).
    pub fn is_empty(&self) -> bool {
        self.faces.is_empty() || self.total <= 0.0
    }

    /// One sample; `None` when the surface has no area.
    pub fn sample(&self, rng: &mut Rng) -> Option<SurfaceSample> {
        if self.is_empty() {
            return None;
        }
        let u = rng.f64() * self.total;
        let k = self
            .cdf
            .partition_point(|&c| c <= u)
            .min(self.faces.len() - 1);
        let face = self.faces[k];
        let t = self.mesh.triangles[face as usize];
        let [a, b, c] = self.mesh.triangle_points(t);
        let (mut r1, mut r2) = (rng.f64(), rng.f64());
        if r1 + r2 > 1.0 {
            r1 = 1.0 - r1;
            r2 = 1.0 - r2;
        }
        let point = a + (b - a) * r1 + (c - a) * r2;
        Some(SurfaceSample {
            point,
            normal: self.mesh.triangle_normal(t),
            face,
        })
    }

    /// `n` samples into `out` (cleared first), so callers can reuse the buffer.
    pub fn sample_into(&self, rng: &mut Rng, n: usize, out: &mut Vec<SurfaceSample>) {
        out.clear();
        out.reserve(n);
        for _ in 0..n {
            match self.sample(rng) {
                Some(s) => out.push(s),
                None => return,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_follow_area() {
        // Two triangles, the second four times larger.
        let m = Mesh::new(
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 5.0],
                [2.0, 0.0, 5.0],
                [0.0, 2.0, 5.0],
            ],
            vec![[0, 1, 2], [3, 4, 5]],
        );
        let s = SurfaceSampler::new(&m);
        let mut rng = Rng::from_u64(3);
        let mut out = Vec::new();
        s.sample_into(&mut rng, 10_000, &mut out);
        let big = out.iter().filter(|p| p.face == 1).count() as f64 / 10_000.0;
        assert!((big - 0.8).abs() < 0.02, "{big}");
        for p in &out {
            let z = if p.face == 0 { 0.0 } else { 5.0 };
            assert!((p.point.z - z).abs() < 1e-12);
            assert!(p.point.x >= -1e-12 && p.point.y >= -1e-12);
            assert!(p.point.x + p.point.y <= (if p.face == 0 { 1.0 } else { 2.0 }) + 1e-9);
        }
    }
}
