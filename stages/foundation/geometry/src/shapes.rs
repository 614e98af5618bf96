//! Analytic closed meshes (box, UV sphere): exact shapes for tests of every stage and for
//! users who want a reference object.

use std::f64::consts::{PI, TAU};

use crate::mesh::Mesh;

/// An axis-aligned box centred at the origin, outward-wound, 8 shared vertices.
pub fn box_mesh(half: [f64; 3]) -> Mesh {
    let [hx, hy, hz] = half.map(|h| h as f32);
    let v = vec![
        [-hx, -hy, -hz],
        [hx, -hy, -hz],
        [hx, hy, -hz],
        [-hx, hy, -hz],
        [-hx, -hy, hz],
        [hx, -hy, hz],
        [hx, hy, hz],
        [-hx, hy, hz],
    ];
    let t = vec![
        [0, 2, 1],
        [0, 3, 2],
        [4, 5, 6],
        [4, 6, 7],
        [0, 1, 5],
        [0, 5, 4],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 0, 4],
        [3, 4, 7],
    ];
    Mesh::new(v, t)
}

/// A UV sphere centred at the origin with shared pole vertices (closed, outward-wound).
pub fn uv_sphere(r: f64, slices: u32, stacks: u32) -> Mesh {
    let mut v = vec![[0.0, 0.0, r as f32]];
    for i in 1..stacks {
        let th = PI * i as f64 / stacks as f64;
        for j in 0..slices {
            let ph = TAU * j as f64 / slices as f64;
            v.push([
                (r * th.sin() * ph.cos()) as f32,
                (r * th.sin() * ph.sin()) as f32,
                (r * th.cos()) as f32,
            ]);
        }
    }
    v.push([0.0, 0.0, -r as f32]);
    let south = (v.len() - 1) as u32;
    let ring = |i: u32, j: u32| 1 + (i - 1) * slices + (j % slices);
    let mut t = Vec::new();
    for j in 0..slices {
        t.push([0, ring(1, j), ring(1, j + 1)]);
        t.push([south, ring(stacks - 1, j + 1), ring(stacks - 1, j)]);
    }
    for i in 1..stacks - 1 {
        for j in 0..slices {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j),
                ring(i + 1, j + 1),
            );
            t.push([a, c, d]);
            t.push([a, d, b]);
        }
    }
    Mesh::new(v, t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_outward_with_the_analytic_volume() {
        let b = box_mesh([0.1, 0.2, 0.3]);
        assert!((b.signed_volume() - 0.048).abs() < 1e-7);
        let s = uv_sphere(1.0, 128, 64);
        let v = 4.0 / 3.0 * PI;
        assert!(s.signed_volume() > 0.99 * v && s.signed_volume() < v);
        assert!(s.validate().is_ok() && b.validate().is_ok());
    }
}
