//! Test meshes built here (parts as separate, touching closed components, like ShapeNet and the
//! procedural source) and a simulator of ShapeNet-part annotation points.

use langshape_geometry::{Mesh, Rng, Similarity, SurfaceSampler};
use nalgebra::{Point3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::geom::axis_rotations;

/// A mesh with its ground-truth label per face.
#[derive(Debug, Clone)]
pub struct Labelled {
    pub mesh: Mesh,
    pub labels: Vec<u8>,
}

impl Labelled {
    fn new() -> Self {
        Self {
            mesh: Mesh::default(),
            labels: Vec::new(),
        }
    }

    fn add(&mut self, part: Mesh, label: u8) {
        self.labels
            .extend(std::iter::repeat_n(label, part.triangles.len()));
        self.mesh.append(&part);
    }
}

fn f32v(p: [f64; 3]) -> [f32; 3] {
    [p[0] as f32, p[1] as f32, p[2] as f32]
}

/// A closed, outward-wound box with each side split into `n` x `n` quads (own vertices per
/// side, like an OBJ with per-face normals).
pub fn box_mesh(min: [f64; 3], max: [f64; 3], n: usize) -> Mesh {
    let mut m = Mesh::default();
    for k in 0..3 {
        let (u, v) = ((k + 1) % 3, (k + 2) % 3);
        for side in [min[k], max[k]] {
            let base = m.vertices.len() as u32;
            for i in 0..=n {
                for j in 0..=n {
                    let mut p = [0.0; 3];
                    p[k] = side;
                    p[u] = min[u] + (max[u] - min[u]) * i as f64 / n as f64;
                    p[v] = min[v] + (max[v] - min[v]) * j as f64 / n as f64;
                    m.vertices.push(f32v(p));
                }
            }
            let id = |i: usize, j: usize| base + (i * (n + 1) + j) as u32;
            for i in 0..n {
                for j in 0..n {
                    let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                    // e_u x e_v = e_k: counter-clockwise seen from +k on the max side.
                    if side == max[k] {
                        m.triangles.push([a, b, c]);
                        m.triangles.push([a, c, d]);
                    } else {
                        m.triangles.push([a, c, b]);
                        m.triangles.push([a, d, c]);
                    }
                }
            }
        }
    }
    m
}

/// A closed cylinder along world axis `axis` from `base`, with `segments` around and `rings`
/// along its length.
pub fn cylinder_mesh(
    base: [f64; 3],
    axis: usize,
    radius: f64,
    height: f64,
    segments: usize,
    rings: usize,
) -> Mesh {
    // Local z maps to `axis`; local x, y to the next two axes cyclically (keeps handedness).
    let world = |lx: f64, ly: f64, lz: f64| {
        let mut p = base;
        p[(axis + 1) % 3] += lx;
        p[(axis + 2) % 3] += ly;
        p[axis] += lz;
        f32v(p)
    };
    let mut m = Mesh::default();
    for i in 0..=rings {
        let z = height * i as f64 / rings as f64;
        for j in 0..segments {
            let th = std::f64::consts::TAU * j as f64 / segments as f64;
            m.vertices
                .push(world(radius * th.cos(), radius * th.sin(), z));
        }
    }
    let id = |i: usize, j: usize| (i * segments + j % segments) as u32;
    for i in 0..rings {
        for j in 0..segments {
            let (a, b, c, d) = (id(i, j), id(i, j + 1), id(i + 1, j + 1), id(i + 1, j));
            m.triangles.push([a, b, c]);
            m.triangles.push([a, c, d]);
        }
    }
    let bottom = m.vertices.len() as u32;
    m.vertices.push(world(0.0, 0.0, 0.0));
    let top = bottom + 1;
    m.vertices.push(world(0.0, 0.0, height));
    for j in 0..segments {
        m.triangles.push([bottom, id(0, j + 1), id(0, j)]);
        m.triangles.push([top, id(rings, j), id(rings, j + 1)]);
    }
    m
}

/// An L of two boxes (labels 0 and 1) with a cylinder handle (label 2) on one side; no proper
/// rotation maps it to itself.
pub fn l_handle(n: usize) -> Labelled {
    let mut o = Labelled::new();
    o.add(box_mesh([0.0, 0.0, 0.0], [0.20, 0.06, 0.05], n), 0);
    o.add(box_mesh([0.0, 0.0, 0.05], [0.06, 0.06, 0.18], n), 1);
    o.add(
        cylinder_mesh([0.13, 0.06, 0.025], 1, 0.015, 0.04, 8 * n, n),
        2,
    );
    o
}

/// A mug: cylinder body (36) and a C-shaped handle of three boxes (37) that enters the body.
pub fn mug(n: usize) -> Labelled {
    let mut o = Labelled::new();
    o.add(
        cylinder_mesh([0.0, 0.0, 0.0], 2, 0.04, 0.10, 12 * n, 2 * n),
        36,
    );
    o.add(
        box_mesh([0.036, -0.008, 0.065], [0.065, 0.008, 0.08], n),
        37,
    );
    o.add(
        box_mesh([0.036, -0.008, 0.025], [0.065, 0.008, 0.04], n),
        37,
    );
    o.add(box_mesh([0.065, -0.008, 0.025], [0.08, 0.008, 0.08], n), 37);
    o
}

/// A toy chair: back (12), seat (13), four legs (14) touching the seat's underside.
pub fn chair(n: usize) -> Labelled {
    let mut o = Labelled::new();
    o.add(box_mesh([-0.05, -0.05, 0.10], [0.05, 0.05, 0.115], n), 13);
    o.add(box_mesh([-0.05, 0.04, 0.115], [0.05, 0.05, 0.22], n), 12);
    for (x, y) in [
        (-0.045, -0.045),
        (0.035, -0.045),
        (-0.045, 0.035),
        (0.035, 0.035),
    ] {
        o.add(box_mesh([x, y, 0.0], [x + 0.01, y + 0.01, 0.10], n), 14);
    }
    o
}

/// A random `object_from_annotation` like ShapeNet-part's: the annotation frame is the object
/// centred, scaled into the unit sphere and rotated by axis permutation `perm` composed with an
/// extra rotation of up to `extra_deg` degrees, plus a small offset.
pub fn random_truth(mesh: &Mesh, perm: usize, extra_deg: f64, rng: &mut Rng) -> Similarity {
    let b = mesh.aabb();
    let c = Vector3::from(b.center());
    let radius = mesh
        .vertices
        .iter()
        .map(|v| (Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64) - c).norm())
        .fold(0.0, f64::max);
    let axis = Unit::new_normalize(Vector3::from(rng.unit_vector()));
    let angle = rng.range(0.0, extra_deg).to_radians();
    let extra = Rotation3::from_axis_angle(&axis, angle);
    let q = extra * Rotation3::from_matrix_unchecked(axis_rotations()[perm]);
    let offset = Vector3::new(rng.range(-0.05, 0.05), rng.range(-0.05, 0.05), 0.0);
    // annotation = q (p - c) / radius + offset; invert for object_from_annotation.
    let annotation_from_object = Similarity::from_parts(
        Translation3::from(offset - q * c / radius),
        UnitQuaternion::from_rotation_matrix(&q),
        1.0 / radius,
    );
    annotation_from_object.inverse()
}

/// `n` annotation points sampled on the surface, labelled by face, mapped into the annotation
/// frame with Gaussian noise `sigma` (annotation units).
pub fn annotate(
    obj: &Labelled,
    object_from_annotation: &Similarity,
    n: usize,
    sigma: f64,
    rng: &mut Rng,
) -> (Vec<[f64; 3]>, Vec<u8>) {
    let sampler = SurfaceSampler::new(&obj.mesh);
    let mut samples = Vec::new();
    sampler.sample_into(rng, n, &mut samples);
    let mut points = Vec::with_capacity(n);
    let mut labels = Vec::with_capacity(n);
    for s in &samples {
        let a = object_from_annotation.inverse_transform_point(&s.point);
        points.push([
            a.x + sigma * rng.normal(),
            a.y + sigma * rng.normal(),
            a.z + sigma * rng.normal(),
        ]);
        labels.push(obj.labels[s.face as usize]);
    }
    (points, labels)
}

/// Largest displacement of the mesh's vertices between mapping them through `truth^-1` then
/// `got`, i.e. the error of `got` at the object's scale (metres); and the rotation error
/// (degrees).
pub fn pose_error(mesh: &Mesh, truth: &Similarity, got: &Similarity) -> (f64, f64) {
    let disp = mesh
        .vertices
        .iter()
        .map(|v| {
            let p = Point3::new(v[0] as f64, v[1] as f64, v[2] as f64);
            (got.transform_point(&truth.inverse_transform_point(&p)) - p).norm()
        })
        .fold(0.0, f64::max);
    let rot = truth
        .isometry
        .rotation
        .angle_to(&got.isometry.rotation)
        .to_degrees();
    (disp, rot)
}
