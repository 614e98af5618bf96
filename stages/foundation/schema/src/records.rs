//! Plain record types, one per table row; the Arrow side lives in [`crate::tables`].

use serde::{Deserialize, Serialize};

/// Per-part numbers of one object, after label transfer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartStats {
    /// Global part label (0..49).
    pub part_label: u8,
    /// One of the 35 part names (or a part name of a declared category).
    pub part_name: String,
    /// Mesh faces carrying this label after transfer.
    pub face_count: u32,
    /// Surface area of those faces in the object frame, m^2.
    pub area_m2: f64,
    /// Annotated source points carrying this label.
    pub annotated_points: u32,
    /// Of the annotation points whose nearest surface point's face carries this label, the
    /// share that carry it themselves; null when no point's face carries it.
    pub annotation_precision: Option<f64>,
    /// Of this label's annotation points, the share whose nearest surface point's face
    /// carries it; null for a label without points.
    pub annotation_recall: Option<f64>,
}

/// One row of the `objects` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectRecord {
    /// `<synset>/<model_id>`.
    pub object_id: String,
    /// ShapeNet synset id of the category.
    pub synset: String,
    /// ShapeNet model id.
    pub model_id: String,
    /// One of the 16 categories or a declared one (lower case).
    pub category: String,
    /// `shapenet`, `shapenet-normal`, `mesh-folder` (a procedural tree is read as `shapenet`).
    pub source_kind: String,
    /// Paths relative to the source roots, as listed in the build's manifest.
    pub mesh_path: String,
    /// Annotation points file.
    pub points_path: String,
    /// Annotation labels file (`.seg`).
    pub labels_path: String,
    /// Metres per unit of the source mesh: object frame = scale * source mesh frame.
    pub scale: f64,
    /// Vertices of the cleaned mesh.
    pub num_vertices: u32,
    /// Faces of the cleaned mesh (what `mesh_labels` and `face_index` index).
    pub num_triangles: u32,
    /// Zero-area faces removed while cleaning.
    pub degenerate_faces_removed: u32,
    /// Duplicate faces removed while cleaning.
    pub duplicate_faces_removed: u32,
    /// Surface area of the cleaned mesh in the object frame, m^2.
    pub surface_area_m2: f64,
    /// Object-frame bounding box, m.
    pub bbox_min_m: [f64; 3],
    /// Object-frame bounding box maximum, m.
    pub bbox_max_m: [f64; 3],
    /// Per-part numbers, one entry per part of the object.
    pub parts: Vec<PartStats>,
    /// Root-mean-square distance of the aligned annotation points to the mesh, m.
    pub icp_rmse_m: f64,
    /// Fraction of aligned annotation points within the inlier distance of the mesh.
    pub icp_fitness: f64,
    /// Similarity `object_from_annotation` (row-major 4x4, includes the scale).
    pub object_from_annotation: [f64; 16],
    /// Area-weighted agreement of transferred face labels with ground truth, when the source
    /// ships ground truth (procedural objects); null otherwise.
    pub label_agreement: Option<f64>,
    /// Share of annotation points whose nearest surface point's face carries their label
    /// (the transfer measured against the annotation, no ground truth needed).
    pub annotation_agreement: f64,
    /// Part labels the annotation has (with enough points) but the transfer lost (their
    /// recall below the threshold): a flagged object, never sound.
    pub lost_parts: Vec<u8>,
    /// Where `scale` came from: `category_range` (drawn from the manifest's `[scale]`),
    /// `native` (the mesh's own metric size) or `given` (a mesh-folder entry's `scale`).
    pub scale_source: String,
    /// The object's mass as the MuJoCo trials simulate it, kg.
    pub mass_kg: f64,
    /// Where `mass_kg` came from: `category_range` (drawn from the category's range, at the
    /// size's quantile when the size was drawn too) or `given` (a mesh-folder entry's).
    pub mass_source: String,
}

/// Which kind of observation a cloud row is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CloudKind {
    /// 10,000 points sampled on the whole surface.
    Full,
    /// One rendered camera view of one table placement.
    Partial,
}

impl CloudKind {
    /// The value written in the `kind` column.
    pub fn as_str(&self) -> &'static str {
        match self {
            CloudKind::Full => "full",
            CloudKind::Partial => "partial",
        }
    }

    /// The kind of a `kind` column value; `None` for an unknown one.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "full" => Some(CloudKind::Full),
            "partial" => Some(CloudKind::Partial),
            _ => None,
        }
    }
}

/// Pinhole intrinsics (OpenCV convention, pixels).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Intrinsics {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Focal length along x, px.
    pub fx: f64,
    /// Focal length along y, px.
    pub fy: f64,
    /// Principal point x, px.
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
}

impl Default for Intrinsics {
    /// RealSense D435-like colour-aligned depth at 640x480.
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            fx: 615.0,
            fy: 615.0,
            cx: 319.5,
            cy: 239.5,
        }
    }
}

/// One row of the `clouds` table: one observation of one object.
#[derive(Debug, Clone, PartialEq)]
pub struct CloudRecord {
    /// `<synset>/<model_id>` of the observed object.
    pub object_id: String,
    /// The object's category (lower case).
    pub category: String,
    /// 0 = full view, 1 + placement * views + viewpoint for partial views.
    pub observation: u16,
    /// Full surface cloud or one partial view.
    pub kind: CloudKind,
    /// Placement and viewpoint index of a partial view; null for the full view.
    pub placement: Option<u16>,
    /// Camera index of a partial view; null for the full view.
    pub viewpoint: Option<u16>,
    /// Points in the object frame, m.
    pub points: Vec<[f32; 3]>,
    /// Unit normals of the surface at each point, object frame.
    pub normals: Vec<[f32; 3]>,
    /// Global part label (0..49) of each point.
    pub labels: Vec<u8>,
    /// Mesh face each point lies on.
    pub face_index: Vec<u32>,
    /// Distinct surface points the view produced before subsampling (ray hits on the object;
    /// for the full view, the number sampled). Below the point count means the view was padded
    /// by sampling with replacement.
    pub hit_count: u32,
    /// Placement pose; null for the full view.
    pub world_from_object: Option<[f64; 16]>,
    /// Camera pose (OpenCV camera frame); null for the full view.
    pub world_from_camera: Option<[f64; 16]>,
    /// Pinhole intrinsics of the camera; null for the full view.
    pub intrinsics: Option<Intrinsics>,
}
