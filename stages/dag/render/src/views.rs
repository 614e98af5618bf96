//! Turning hits and surface samples into `clouds` records: fixed point counts per view by
//! seeded subsampling or padding, and the full (omni) cloud.

use langshape_geometry::{Mesh, Rng, SurfaceSampler};
use langshape_schema::{CloudKind, CloudRecord, Intrinsics};

use crate::error::RenderError;
use crate::raycast::SurfaceHit;

/// Chooses exactly `n` indices into `0..hits` (into `out`, cleared first, capacity kept).
///
/// With `hits >= n`: `n` distinct indices, uniformly without replacement (partial
/// Fisher-Yates). With `0 < hits < n`: every hit once plus `n - hits` drawn with replacement,
/// shuffled so the duplicates are not all at the end. With no hits: empty.
pub fn select_indices(hits: usize, n: usize, rng: &mut Rng, out: &mut Vec<u32>) {
    out.clear();
    if hits == 0 || n == 0 {
        return;
    }
    out.extend(0..hits as u32);
    if hits >= n {
        for i in 0..n {
            let j = i + rng.below((hits - i) as u64) as usize;
            out.swap(i, j);
        }
        out.truncate(n);
    } else {
        for _ in hits..n {
            out.push(rng.below(hits as u64) as u32);
        }
        rng.shuffle(out);
    }
}

/// Identity and poses of one partial view's record.
#[derive(Debug, Clone, Copy)]
pub struct ViewMeta<'a> {
    /// The object's id (`<synset>/<model_id>`).
    pub object_id: &'a str,
    /// The object's category name.
    pub category: &'a str,
    /// Index of the record among the object's observations (0 is the full cloud).
    pub observation: u16,
    /// Index of the table placement.
    pub placement: u16,
    /// Index of the viewpoint within the placement.
    pub viewpoint: u16,
    /// Row-major 4x4.
    pub world_from_object: [f64; 16],
    /// Row-major 4x4, OpenCV camera frame.
    pub world_from_camera: [f64; 16],
    /// The camera intrinsics the view was cast with.
    pub intrinsics: Intrinsics,
}

/// The record of one partial view from its hits and the chosen indices.
pub fn partial_view_record(
    hits: &[SurfaceHit],
    indices: &[u32],
    face_labels: &[u8],
    meta: &ViewMeta<'_>,
) -> CloudRecord {
    let n = indices.len();
    let mut points = Vec::with_capacity(n);
    let mut normals = Vec::with_capacity(n);
    let mut labels = Vec::with_capacity(n);
    let mut face_index = Vec::with_capacity(n);
    for h in indices.iter().filter_map(|&i| hits.get(i as usize)) {
        points.push(h.point_object);
        normals.push(h.normal_object);
        labels.push(face_labels.get(h.face as usize).copied().unwrap_or(u8::MAX));
        face_index.push(h.face);
    }
    CloudRecord {
        object_id: meta.object_id.to_string(),
        category: meta.category.to_string(),
        observation: meta.observation,
        kind: CloudKind::Partial,
        placement: Some(meta.placement),
        viewpoint: Some(meta.viewpoint),
        points,
        normals,
        labels,
        face_index,
        hit_count: hits.len() as u32,
        world_from_object: Some(meta.world_from_object),
        world_from_camera: Some(meta.world_from_camera),
        intrinsics: Some(meta.intrinsics),
    }
}

/// The full cloud: `n` area-weighted surface samples in the object frame with their faces'
/// labels and normals (by the right-hand rule of the face's vertex order; there is no camera
/// to orient them towards).
pub fn full_view(
    mesh: &Mesh,
    face_labels: &[u8],
    object_id: &str,
    category: &str,
    n: u32,
    rng: &mut Rng,
) -> Result<CloudRecord, RenderError> {
    let sampler = SurfaceSampler::new(mesh);
    if sampler.is_empty() {
        return Err(RenderError::NoSurface);
    }
    let mut samples = Vec::new();
    sampler.sample_into(rng, n as usize, &mut samples);
    if samples.len() != n as usize {
        return Err(RenderError::NoSurface);
    }
    let f32x3 = |v: [f64; 3]| [v[0] as f32, v[1] as f32, v[2] as f32];
    Ok(CloudRecord {
        object_id: object_id.to_string(),
        category: category.to_string(),
        observation: 0,
        kind: CloudKind::Full,
        placement: None,
        viewpoint: None,
        points: samples
            .iter()
            .map(|s| f32x3([s.point.x, s.point.y, s.point.z]))
            .collect(),
        normals: samples
            .iter()
            .map(|s| f32x3([s.normal.x, s.normal.y, s.normal.z]))
            .collect(),
        labels: samples
            .iter()
            .map(|s| face_labels.get(s.face as usize).copied().unwrap_or(u8::MAX))
            .collect(),
        face_index: samples.iter().map(|s| s.face).collect(),
        hit_count: n,
        world_from_object: None,
        world_from_camera: None,
        intrinsics: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn selection_without_and_with_replacement() {
        let mut rng = Rng::from_u64(5);
        let mut out = Vec::new();
        select_indices(10_000, 4096, &mut rng, &mut out);
        assert_eq!(out.len(), 4096);
        let mut s = out.clone();
        s.sort_unstable();
        s.dedup();
        assert_eq!(s.len(), 4096, "duplicates without replacement");
        assert!(out.iter().all(|&i| i < 10_000));

        select_indices(100, 4096, &mut rng, &mut out);
        assert_eq!(out.len(), 4096);
        let mut s = out.clone();
        s.sort_unstable();
        s.dedup();
        assert_eq!(s.len(), 100, "every hit is kept at least once");
        // Shuffled: the first 100 are not simply 0..100.
        assert_ne!(&out[..100], &(0..100).collect::<Vec<u32>>()[..]);

        select_indices(0, 4096, &mut rng, &mut out);
        assert!(out.is_empty());
        let mut a = Vec::new();
        let mut b = Vec::new();
        select_indices(5000, 4096, &mut Rng::from_u64(1), &mut a);
        select_indices(5000, 4096, &mut Rng::from_u64(1), &mut b);
        assert_eq!(a, b);
    }
}
