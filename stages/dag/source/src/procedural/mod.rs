//! The embedded procedural data source: part-labelled meshes of the 16 ShapeNet-part
//! categories in the ShapeNetCore v2 `model_normalized` frame, and their ShapeNet-part v0
//! style annotation point clouds.
//!
//! Generators work in free model units; [`generate`] then centres the object on its bounding
//! box and scales it to a bounding-box diagonal of exactly 1, as `model_normalized` is.

mod aircraft;
mod carried;
mod furniture;
mod fused;
mod objects;
mod prim;
mod tools;
mod vehicles;

use langshape_geometry::{Mesh, Rng, Similarity, SurfaceSampler};
use langshape_schema::Category;
use nalgebra::{Translation3, UnitQuaternion, Vector3};

use prim::Builder;

/// The point count of a ShapeNet-part v0 annotation cloud.
pub const DEFAULT_ANNOTATION_POINTS: usize = 2500;

/// Standard deviation of the noise added to annotation points, in v0 units.
pub const ANNOTATION_NOISE_SIGMA_V0: f64 = 0.002;

/// One generated object, in the v2 frame (+Y up, front +Z, unit bounding-box diagonal).
#[derive(Debug, Clone, PartialEq)]
pub struct ProceduralObject {
    /// The category it was generated for.
    pub category: &'static Category,
    /// The surface, closed part by part, in the v2 frame.
    pub mesh: Mesh,
    /// Local label (1..=k) of each triangle of `mesh`.
    pub face_labels: Vec<u8>,
}

/// A v0-style annotation cloud and the transform that put it in the v0 frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Annotation {
    /// Points in the v0 frame (centroid at 0, largest norm 1 before the noise).
    pub points: Vec<[f64; 3]>,
    /// Local label (1..=k) of each point.
    pub labels: Vec<u8>,
    /// Unit surface normal at each point, in the v0 axes (for the `_normal` variant).
    pub normals: Vec<[f64; 3]>,
    /// Maps the noise-free v2 surface points onto `points` (up to the noise).
    pub v0_from_v2: Similarity,
}

/// Generates one object of `category`; the same `rng` state gives the same bytes.
pub fn generate(category: &'static Category, rng: &mut Rng) -> ProceduralObject {
    let mut b = Builder::with_capacity(8192, 12288);
    objects::build(category.name, &mut b, rng);
    let (mesh, face_labels) = normalised(b);
    ProceduralObject {
        category,
        mesh,
        face_labels,
    }
}

/// Generates the single-component ("fused") variant of `category`, whose parts grow out of
/// each other as one closed surface; `None` for a category without one (mug, chair and lamp
/// have one).
pub fn generate_fused(category: &'static Category, rng: &mut Rng) -> Option<ProceduralObject> {
    let mut b = Builder::with_capacity(8192, 12288);
    if !fused::build_fused(category.name, &mut b, rng) {
        return None;
    }
    let (mesh, face_labels) = normalised(b);
    Some(ProceduralObject {
        category,
        mesh,
        face_labels,
    })
}

/// Centres on the bounding box and scales to a unit diagonal, then narrows to f32.
fn normalised(b: Builder) -> (Mesh, Vec<u8>) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in &b.vertices {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let centre = (lo + hi) * 0.5;
    let diagonal = (hi - lo).norm();
    let scale = if diagonal > 0.0 && diagonal.is_finite() {
        1.0 / diagonal
    } else {
        1.0
    };
    let vertices = b
        .vertices
        .iter()
        .map(|p| {
            let q = (p - centre) * scale;
            [q.x as f32, q.y as f32, q.z as f32]
        })
        .collect();
    (Mesh::new(vertices, b.triangles), b.labels)
}

/// The rotation `v0_from_v2` between the ShapeNetCore v2 and ShapeNet-part v0 axes:
/// (x, y, z) -> (z, y, -x), a quarter turn about +y.
pub fn v2_to_v0() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2)
}

/// `n` area-weighted surface points with labels, in the v0 frame; see [`annotate`].
pub fn annotation_points(
    obj: &ProceduralObject,
    rng: &mut Rng,
    n: usize,
) -> (Vec<[f64; 3]>, Vec<u8>) {
    let a = annotate(obj, rng, n);
    (a.points, a.labels)
}

/// `n` area-weighted surface points with their labels, rotated into the v0 axes by
/// [`v2_to_v0`], centred on their centroid, scaled to a largest norm of 1, then jittered by
/// Gaussian noise of [`ANNOTATION_NOISE_SIGMA_V0`] per coordinate.
pub fn annotate(obj: &ProceduralObject, rng: &mut Rng, n: usize) -> Annotation {
    let sampler = SurfaceSampler::new(&obj.mesh);
    let rotation = v2_to_v0();
    let mut points = Vec::with_capacity(n);
    let mut labels = Vec::with_capacity(n);
    let mut normals = Vec::with_capacity(n);
    for _ in 0..n {
        let Some(s) = sampler.sample(rng) else { break };
        points.push(rotation * s.point.coords);
        let nrm = rotation * s.normal;
        normals.push([nrm.x, nrm.y, nrm.z]);
        labels.push(obj.face_labels.get(s.face as usize).copied().unwrap_or(0));
    }
    let centroid = if points.is_empty() {
        Vector3::zeros()
    } else {
        points.iter().sum::<Vector3<f64>>() / points.len() as f64
    };
    let radius = points
        .iter()
        .map(|p| (p - centroid).norm())
        .fold(0.0, f64::max);
    let scale = if radius > 0.0 { 1.0 / radius } else { 1.0 };
    let v0_from_v2 = Similarity::from_parts(Translation3::from(-centroid * scale), rotation, scale);
    let points = points
        .iter()
        .map(|p| {
            let q = (p - centroid) * scale;
            let mut out = [q.x, q.y, q.z];
            for c in &mut out {
                *c += ANNOTATION_NOISE_SIGMA_V0 * rng.normal();
            }
            out
        })
        .collect();
    Annotation {
        points,
        labels,
        normals,
        v0_from_v2,
    }
}

#[cfg(test)]
mod tests;
