//! Triangle meshes: validation, cleaning, statistics and rigid/similarity transforms.

use nalgebra::{Point3, Vector3};

use crate::frames::Similarity;

/// Why a mesh cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// The mesh has no vertices.
    #[error("mesh has no vertices")]
    NoVertices,
    /// The mesh has no triangles.
    #[error("mesh has no triangles")]
    NoTriangles,
    /// A vertex has a NaN or infinite coordinate.
    #[error("vertex {index} is not finite ({value:?})")]
    NonFiniteVertex {
        /// Index of the vertex.
        index: usize,
        /// Its coordinates.
        value: [f32; 3],
    },
    /// A triangle refers to a vertex past the end of the vertex list.
    #[error("triangle {face} refers to vertex {vertex}, but the mesh has only {count} vertices")]
    IndexOutOfRange {
        /// Index of the triangle.
        face: usize,
        /// The vertex index it refers to.
        vertex: u32,
        /// Vertices the mesh has.
        count: usize,
    },
    /// Cleaning removed every triangle as zero-area.
    #[error("every triangle is degenerate (zero area)")]
    AllDegenerate,
    /// The mesh has more triangles than a caller's limit.
    #[error("mesh has {triangles} triangles, above the limit of {limit}")]
    TooLarge {
        /// Triangles the mesh has.
        triangles: usize,
        /// The most allowed.
        limit: usize,
    },
}

/// An axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb3 {
    /// Smallest x, y, z.
    pub min: [f64; 3],
    /// Largest x, y, z.
    pub max: [f64; 3],
}

impl Aabb3 {
    /// The inverted box (min +inf, max -inf) that the first [`Self::grow`] replaces.
    pub fn empty() -> Self {
        Self {
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
        }
    }

    /// Extends the box to contain `p`.
    pub fn grow(&mut self, p: [f64; 3]) {
        for (k, v) in p.into_iter().enumerate() {
            self.min[k] = self.min[k].min(v);
            self.max[k] = self.max[k].max(v);
        }
    }

    /// The smallest box containing the points ([`Self::empty`] for none).
    pub fn from_points<I: IntoIterator<Item = [f64; 3]>>(it: I) -> Self {
        let mut b = Self::empty();
        for p in it {
            b.grow(p);
        }
        b
    }

    /// Size along x, y, z.
    pub fn extents(&self) -> [f64; 3] {
        [
            self.max[0] - self.min[0],
            self.max[1] - self.min[1],
            self.max[2] - self.min[2],
        ]
    }

    /// Centre point.
    pub fn center(&self) -> [f64; 3] {
        [
            0.5 * (self.max[0] + self.min[0]),
            0.5 * (self.max[1] + self.min[1]),
            0.5 * (self.max[2] + self.min[2]),
        ]
    }

    /// Length of the diagonal from min to max.
    pub fn diagonal(&self) -> f64 {
        let e = self.extents();
        (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
    }

    /// The 8 corners; bit k of the index picks min (0) or max (1) on axis k.
    pub fn corners(&self) -> [[f64; 3]; 8] {
        let mut out = [[0.0; 3]; 8];
        for (i, c) in out.iter_mut().enumerate() {
            for (k, v) in c.iter_mut().enumerate() {
                *v = if i >> k & 1 == 0 {
                    self.min[k]
                } else {
                    self.max[k]
                };
            }
        }
        out
    }
}

/// Summary numbers recorded in the `objects` table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshStats {
    /// Vertices of the mesh.
    pub num_vertices: usize,
    /// Triangles of the mesh.
    pub num_triangles: usize,
    /// Sum of the triangle areas, in squared mesh units.
    pub surface_area: f64,
    /// Bounding box of the vertices.
    pub bbox: Aabb3,
}

/// An indexed triangle mesh (f32 vertices as parry3d wants them, u32 indices).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions, in the mesh's frame and units.
    pub vertices: Vec<[f32; 3]>,
    /// Vertex indices of each triangle; their order gives the normal by the right-hand rule.
    pub triangles: Vec<[u32; 3]>,
}

/// What [`Mesh::clean`] removed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CleanReport {
    /// Zero-area triangles and triangles repeating a vertex.
    pub degenerate_removed: usize,
    /// Triangles with the same vertex set as an earlier one.
    pub duplicates_removed: usize,
}

impl Mesh {
    /// A mesh from its vertices and triangles, unvalidated.
    pub fn new(vertices: Vec<[f32; 3]>, triangles: Vec<[u32; 3]>) -> Self {
        Self {
            vertices,
            triangles,
        }
    }

    /// Checks the structural invariants every stage relies on.
    pub fn validate(&self) -> Result<(), MeshError> {
        if self.vertices.is_empty() {
            return Err(MeshError::NoVertices);
        }
        if self.triangles.is_empty() {
            return Err(MeshError::NoTriangles);
        }
        for (index, v) in self.vertices.iter().enumerate() {
            if !v.iter().all(|c| c.is_finite()) {
                return Err(MeshError::NonFiniteVertex { index, value: *v });
            }
        }
        let count = self.vertices.len();
        for (face, t) in self.triangles.iter().enumerate() {
            for &vertex in t {
                if vertex as usize >= count {
                    return Err(MeshError::IndexOutOfRange {
                        face,
                        vertex,
                        count,
                    });
                }
            }
        }
        Ok(())
    }

    /// Drops zero-area and duplicate triangles (real ShapeNet meshes carry many of both) and
    /// returns the kept face indices so per-face data can follow. Call after [`Self::validate`].
    pub fn clean(&mut self) -> Result<(CleanReport, Vec<usize>), MeshError> {
        let mut report = CleanReport::default();
        let mut seen = std::collections::HashSet::with_capacity(self.triangles.len());
        let mut kept = Vec::with_capacity(self.triangles.len());
        let mut out = Vec::with_capacity(self.triangles.len());
        for (i, t) in self.triangles.iter().enumerate() {
            if self.triangle_area(*t) <= 0.0 || t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                report.degenerate_removed += 1;
                continue;
            }
            let mut key = *t;
            key.sort_unstable();
            if !seen.insert(key) {
                report.duplicates_removed += 1;
                continue;
            }
            kept.push(i);
            out.push(*t);
        }
        if out.is_empty() {
            return Err(MeshError::AllDegenerate);
        }
        self.triangles = out;
        Ok((report, kept))
    }

    /// Vertex `i` in f64.
    pub fn vertex(&self, i: u32) -> Point3<f64> {
        let v = self.vertices[i as usize];
        Point3::new(v[0] as f64, v[1] as f64, v[2] as f64)
    }

    /// The three corners of triangle `t`.
    pub fn triangle_points(&self, t: [u32; 3]) -> [Point3<f64>; 3] {
        [self.vertex(t[0]), self.vertex(t[1]), self.vertex(t[2])]
    }

    /// Area of triangle `t`, in squared mesh units.
    pub fn triangle_area(&self, t: [u32; 3]) -> f64 {
        let [a, b, c] = self.triangle_points(t);
        0.5 * (b - a).cross(&(c - a)).norm()
    }

    /// Unit normal by the right-hand rule of the vertex order (zero for degenerate faces).
    pub fn triangle_normal(&self, t: [u32; 3]) -> Vector3<f64> {
        let [a, b, c] = self.triangle_points(t);
        let n = (b - a).cross(&(c - a));
        let l = n.norm();
        if l > 0.0 { n / l } else { Vector3::zeros() }
    }

    /// Area of every triangle, in face order.
    pub fn triangle_areas(&self) -> Vec<f64> {
        self.triangles
            .iter()
            .map(|t| self.triangle_area(*t))
            .collect()
    }

    /// Sum of the triangle areas.
    pub fn surface_area(&self) -> f64 {
        self.triangles.iter().map(|t| self.triangle_area(*t)).sum()
    }

    /// Bounding box of the vertices (also those no triangle uses).
    pub fn aabb(&self) -> Aabb3 {
        Aabb3::from_points(
            self.vertices
                .iter()
                .map(|v| [v[0] as f64, v[1] as f64, v[2] as f64]),
        )
    }

    /// Vertex and triangle counts, surface area and bounding box.
    pub fn stats(&self) -> MeshStats {
        MeshStats {
            num_vertices: self.vertices.len(),
            num_triangles: self.triangles.len(),
            surface_area: self.surface_area(),
            bbox: self.aabb(),
        }
    }

    /// Applies `b_from_a` to every vertex, mapping a mesh in frame a into frame b.
    pub fn transformed(&self, b_from_a: &Similarity) -> Mesh {
        Mesh {
            vertices: self
                .vertices
                .iter()
                .map(|v| {
                    let p = b_from_a.transform_point(&Point3::new(
                        v[0] as f64,
                        v[1] as f64,
                        v[2] as f64,
                    ));
                    [p.x as f32, p.y as f32, p.z as f32]
                })
                .collect(),
            triangles: self.triangles.clone(),
        }
    }

    /// Appends another mesh, offsetting its indices.
    pub fn append(&mut self, other: &Mesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.triangles.extend(
            other
                .triangles
                .iter()
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
    }

    /// Signed volume by the divergence theorem; positive for a closed, outward-wound mesh.
    pub fn signed_volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = self.triangle_points(*t);
                a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> Mesh {
        Mesh::new(
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
            ],
            vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        )
    }

    #[test]
    fn validate_rejects_nan_and_bad_index() {
        let mut m = tetra();
        assert!(m.validate().is_ok());
        m.vertices[2][1] = f32::NAN;
        assert!(matches!(
            m.validate(),
            Err(MeshError::NonFiniteVertex { index: 2, .. })
        ));
        let mut m = tetra();
        m.triangles.push([0, 1, 9]);
        assert!(matches!(
            m.validate(),
            Err(MeshError::IndexOutOfRange {
                face: 4,
                vertex: 9,
                ..
            })
        ));
        assert_eq!(Mesh::default().validate(), Err(MeshError::NoVertices));
    }

    #[test]
    fn clean_drops_degenerate_and_duplicates() {
        let mut m = tetra();
        m.triangles.push([0, 1, 1]);
        m.triangles.push([2, 1, 0]);
        let (r, kept) = m.clean().unwrap();
        assert_eq!(r.degenerate_removed, 1);
        assert_eq!(r.duplicates_removed, 1);
        assert_eq!(kept, vec![0, 1, 2, 3]);
    }

    #[test]
    fn volume_and_area() {
        let m = tetra();
        assert!((m.signed_volume() - 1.0 / 6.0).abs() < 1e-12);
        let area = 1.5 + 3f64.sqrt() / 2.0;
        assert!((m.surface_area() - area).abs() < 1e-6);
    }
}
