//! The renderer stage: part-labelled point-cloud observations of one object, as in LangSHAPE's
//! "Point Cloud Observation with Semantics": one full (omni) cloud sampled on the surface and
//! partial views of random stable table placements seen by a depth camera.
//!
//! Frames (see DESIGN.md): object frame = the scaled mesh frame; world frame = table top at
//! z = 0, z up, metres; camera frame = OpenCV (x right, y down, z forward). Clouds are stored
//! in the object frame with the poses needed to recover camera-frame clouds.
//!
//! Randomness comes only from [`SeedKey`] streams with stage `"render"`, the object id, part
//! -1 and an index per purpose ([`stream_index`]), so a record never depends on threads or
//! on the order objects are rendered in.

#![warn(missing_docs)]

mod camera;
mod error;
mod params;
mod placement;
mod raycast;
#[cfg(test)]
mod test_meshes;
mod views;

pub use camera::{CameraView, draw_camera, look_at, ring_cameras};
pub use error::RenderError;
pub use params::{MAX_POINTS_PER_OBSERVATION, RenderParams};
pub use placement::{
    Placement, StableFacet, StablePlacements, center_of_mass, is_closed, sample_placement,
    stable_placements,
};
pub use raycast::{
    DepthImage, ObjectRenderer, PixelRect, SurfaceHit, ViewStats, render_depth_view,
};
pub use views::{ViewMeta, full_view, partial_view_record, select_indices};

use langshape_geometry::{Mesh, Rng, SeedKey, pose_to_row_major};
use langshape_schema::CloudRecord;

/// The stage name in every seed key of this crate.
pub const STAGE: &str = "render";

/// What a random stream of this stage is used for; with its sub-index it forms the
/// [`SeedKey`] index (`purpose << 32 | sub`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// Full-view surface sampling (sub 0).
    FullView = 1,
    /// Facet, yaw and table position of placement `p` (sub = p).
    Placement = 2,
    /// Ring start and per-camera draws of placement `p` (sub = p).
    Cameras = 3,
    /// Camera re-draws of view `p * views + v` when it had too few hits.
    CameraRetry = 4,
    /// Subsampling / padding of view `p * views + v`.
    Subsample = 5,
}

/// The seed-key index of a stream.
pub fn stream_index(stream: Stream, sub: u32) -> u64 {
    (stream as u64) << 32 | sub as u64
}

/// The generator of one stream of one object.
pub fn stream_rng(build_seed: u64, object_id: &str, stream: Stream, sub: u32) -> Rng {
    SeedKey {
        build_seed,
        stage: STAGE,
        object_id,
        part: -1,
        index: stream_index(stream, sub),
    }
    .rng()
}

/// Renders every observation of one object: record 0 is the full cloud, then
/// `1 + placement * views_per_placement + viewpoint` for each partial view (13 records with
/// the default parameters).
///
/// `face_labels[f]` is the global part label of triangle `f` of `mesh_in_object`. A view in
/// which no ray hits the object fails the whole object with [`RenderError::EmptyView`]: the
/// caller decides (quarantine).
pub fn render_object(
    mesh_in_object: &Mesh,
    face_labels: &[u8],
    object_id: &str,
    category: &str,
    build_seed: u64,
    params: &RenderParams,
) -> Result<Vec<CloudRecord>, RenderError> {
    params.validate()?;
    mesh_in_object.validate()?;
    if face_labels.len() != mesh_in_object.triangles.len() {
        return Err(RenderError::LabelCount {
            labels: face_labels.len(),
            faces: mesh_in_object.triangles.len(),
        });
    }
    let mut out = Vec::with_capacity(params.observations());
    let mut full_rng = stream_rng(build_seed, object_id, Stream::FullView, 0);
    out.push(full_view(
        mesh_in_object,
        face_labels,
        object_id,
        category,
        params.full_points,
        &mut full_rng,
    )?);

    let stable = stable_placements(mesh_in_object)?;
    let mut renderer = ObjectRenderer::new(mesh_in_object)?;
    let mut index_buf: Vec<u32> = Vec::new();
    let views = params.views_per_placement;
    for p in 0..params.placements {
        let mut rng = stream_rng(build_seed, object_id, Stream::Placement, p as u32);
        let placement = sample_placement(mesh_in_object, &stable, params, &mut rng);
        let target = nalgebra::Point3::from(placement.world_aabb.center());
        let radius = 0.5 * placement.world_aabb.diagonal();
        let mut cam_rng = stream_rng(build_seed, object_id, Stream::Cameras, p as u32);
        let cameras = ring_cameras(&target, radius, params, &mut cam_rng);
        for (v, first) in cameras.iter().enumerate() {
            let v = v as u16;
            let view_index = p as u32 * views as u32 + v as u32;
            let mut camera = *first;
            let mut stats = renderer.cast_view(
                &placement.world_from_object,
                &camera.world_from_camera,
                &params.intrinsics,
                params.max_depth_m,
            );
            if (stats.hits as u64) < params.min_view_hits as u64 && params.camera_retries > 0 {
                let mut retry_rng =
                    stream_rng(build_seed, object_id, Stream::CameraRetry, view_index);
                let mut best = (stats.hits, camera);
                for _ in 0..params.camera_retries {
                    let c = draw_camera(
                        &target,
                        radius,
                        camera.azimuth_slot_rad,
                        params,
                        &mut retry_rng,
                    );
                    let s = renderer.cast_view(
                        &placement.world_from_object,
                        &c.world_from_camera,
                        &params.intrinsics,
                        params.max_depth_m,
                    );
                    if s.hits > best.0 {
                        best = (s.hits, c);
                    }
                    if s.hits as u64 >= params.min_view_hits as u64 {
                        break;
                    }
                }
                // Re-cast the winner so the hit buffer holds its rays (retries are rare).
                camera = best.1;
                stats = renderer.cast_view(
                    &placement.world_from_object,
                    &camera.world_from_camera,
                    &params.intrinsics,
                    params.max_depth_m,
                );
            }
            if stats.hits == 0 {
                return Err(RenderError::EmptyView {
                    placement: p,
                    viewpoint: v,
                });
            }
            let mut sub_rng = stream_rng(build_seed, object_id, Stream::Subsample, view_index);
            select_indices(
                renderer.hits().len(),
                params.points_per_view as usize,
                &mut sub_rng,
                &mut index_buf,
            );
            out.push(partial_view_record(
                renderer.hits(),
                &index_buf,
                face_labels,
                &ViewMeta {
                    object_id,
                    category,
                    observation: 1 + view_index as u16,
                    placement: p,
                    viewpoint: v,
                    world_from_object: pose_to_row_major(&placement.world_from_object),
                    world_from_camera: pose_to_row_major(&camera.world_from_camera),
                    intrinsics: params.intrinsics,
                },
            ));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
