//! Face labels from aligned annotation points: each triangle votes with its centroid and a few
//! random points on it (label of the nearest annotation point), then an optional
//! connected-component cleanup.
//!
//! Why the cleanup: ShapeNet parts (and our procedural ones) are separate components that touch.
//! Where a leg meets a seat, the leg's hidden end cap and the strip of leg next to the seat lie
//! nearer to seat points than to leg points, so nearest-neighbour voting mislabels them. A
//! component that is almost entirely one label (>= `component_majority` of its area, 0.9 by
//! default) is therefore given that label throughout. The threshold keeps it safe on real
//! meshes: when two parts happen to be one component (shared edges), neither usually reaches
//! the threshold and nothing changes; only a part smaller than a tenth of a component it is
//! seamlessly joined to could be absorbed, which the parameter controls.
//!
//! The cleanups may remove stray votes but never erase a part the annotation supports: the
//! component-majority rule leaves alone the faces of a label that enough annotation points
//! lie on, unambiguously, within that component ([`crate::support`]). Real meshes fuse
//! parts into one component (a mug's handle, a chair's legs, a lamp's arm); without the rule a
//! handle of 5% of its mug's area was relabelled `body` as a whole.
//!
//! Contact zones: where two parts touch with coincident or nearly coincident surfaces (a roof
//! lying on a car body, a drawer flush under a table top), the annotation points of both parts
//! are equally near, so a large share of a component can vote for its neighbour and the
//! majority rule above cannot act. Such a foreign vote is *explained* when a different
//! component whose own majority is the voted label lies within a short distance (a small
//! multiple of the annotation-point spacing) of the face; the face then takes its own
//! component's majority. A genuine second part inside one component (real ShapeNet meshes
//! have those) is untouched unless another component of its label touches it there.
//!
//! Components are connected across manifold edges (shared by exactly two faces) after welding
//! vertices by exact position: welding because OBJ loaders split vertices at UV and normal
//! seams, which would otherwise cut every part into fragments; manifold edges only because two
//! closed parts that share an edge line (coincident corners) put four faces on that edge, and
//! must stay two components.

use kiddo::SquaredEuclidean;
use langshape_geometry::{Mesh, SeedKey, SurfaceSampler};

use crate::align::{STAGE, Tree, build_tree};
use crate::error::TransferError;
use crate::geom::{points_bbox, vertex};
use crate::params::TransferParams;
use crate::support::{AnnotationAgreement, Support, SurfaceIndex};

/// `SeedKey::index` of the per-face voting points.
const STREAM_VOTES: u64 = 2;
/// `SeedKey::index` of the surface samples of the contact cleanup.
const STREAM_CONTACT: u64 = 3;
/// `SeedKey::index` of the surface samples that locate the annotation points.
const STREAM_SUPPORT: u64 = 4;
/// Surface samples per annotation point for the contact cleanup's proximity trees.
const CONTACT_SAMPLES_PER_POINT: usize = 8;

/// Labels of every face of a mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct FaceLabels {
    /// One label per triangle, in the mesh's face order.
    pub labels: Vec<u8>,
    /// Surface area per label present, square metres (object frame), ascending by label.
    pub per_label_area: Vec<(u8, f64)>,
    /// Faces whose vote the component cleanup overrode.
    pub relabelled_faces: usize,
    /// Their area, square metres.
    pub relabelled_area: f64,
    /// Number of connected components (across manifold edges) of the welded mesh.
    pub components: usize,
    /// Faces the component-majority cleanup left alone because the annotation supports
    /// their label there.
    pub protected_faces: usize,
    /// The final labels measured against the annotation points (precision and recall per
    /// part at the points' nearest surface points).
    pub annotation: AnnotationAgreement,
}

/// Labels every face of `mesh` by voting over points on it; see the module documentation.
///
/// `aligned_points_in_object` are the annotation points already mapped into the mesh's frame
/// (see [`crate::Alignment::transform_points`]); `point_labels` holds one label per point.
pub fn transfer_face_labels(
    mesh: &Mesh,
    aligned_points_in_object: &[[f64; 3]],
    point_labels: &[u8],
    params: &TransferParams,
    build_seed: u64,
    object_id: &str,
) -> Result<FaceLabels, TransferError> {
    params.validate()?;
    mesh.validate()?;
    points_bbox("aligned annotation points", aligned_points_in_object)?;
    if point_labels.len() != aligned_points_in_object.len() {
        return Err(TransferError::LabelCountMismatch {
            points: aligned_points_in_object.len(),
            labels: point_labels.len(),
        });
    }
    let points_f32: Vec<[f32; 3]> = aligned_points_in_object
        .iter()
        .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
        .collect();
    let tree = build_tree("aligned annotation points", &points_f32)?;
    let mut rng = SeedKey {
        build_seed,
        stage: STAGE,
        object_id,
        part: -1,
        index: STREAM_VOTES,
    }
    .rng();

    let mut labels = Vec::with_capacity(mesh.triangles.len());
    // (label, votes, nearest squared distance among its voters); reused for every face.
    let mut votes: Vec<(u8, u32, f32)> = Vec::with_capacity(params.samples_per_face + 1);
    for t in &mesh.triangles {
        let (a, b, c) = (vertex(mesh, t[0]), vertex(mesh, t[1]), vertex(mesh, t[2]));
        votes.clear();
        for k in 0..=params.samples_per_face {
            let p = if k == 0 {
                (a + b + c) / 3.0
            } else {
                let (mut r1, mut r2) = (rng.f64(), rng.f64());
                if r1 + r2 > 1.0 {
                    r1 = 1.0 - r1;
                    r2 = 1.0 - r2;
                }
                a + (b - a) * r1 + (c - a) * r2
            };
            let nn = tree
                .query(&[p.x as f32, p.y as f32, p.z as f32])
                .nearest_one::<SquaredEuclidean<f32>>()
                .execute();
            let label = point_labels[nn.item as usize];
            match votes.iter_mut().find(|v| v.0 == label) {
                Some(v) => {
                    v.1 += 1;
                    v.2 = v.2.min(nn.distance);
                }
                None => votes.push((label, 1, nn.distance)),
            }
        }
        // Most votes; ties go to the label with the nearest voter, then the smaller label.
        let winner = votes
            .iter()
            .min_by(|x, y| y.1.cmp(&x.1).then(x.2.total_cmp(&y.2)).then(x.0.cmp(&y.0)))
            .map_or(0, |v| v.0);
        labels.push(winner);
    }

    let areas = mesh.triangle_areas();
    let (component, components) = face_components(mesh);
    let total: f64 = areas.iter().sum();
    let spacing_m = (total / aligned_points_in_object.len().max(1) as f64).sqrt();
    let located = SurfaceIndex::new(
        mesh,
        CONTACT_SAMPLES_PER_POINT * aligned_points_in_object.len(),
        &mut SeedKey {
            build_seed,
            stage: STAGE,
            object_id,
            part: -1,
            index: STREAM_SUPPORT,
        }
        .rng(),
    )?
    .locate(
        aligned_points_in_object,
        &component,
        params.support_margin_spacings * spacing_m,
    );
    let support = Support::count(&located, point_labels, &component);
    let mut relabelled = (0usize, 0.0f64);
    let mut protected_faces = 0usize;
    if params.contact_cleanup && params.contact_radius_spacings > 0.0 {
        let c = contact_cleanup(
            mesh,
            &mut labels,
            &areas,
            &component,
            components,
            params.contact_radius_spacings * spacing_m,
            CONTACT_SAMPLES_PER_POINT * aligned_points_in_object.len(),
            &mut SeedKey {
                build_seed,
                stage: STAGE,
                object_id,
                part: -1,
                index: STREAM_CONTACT,
            }
            .rng(),
        )?;
        relabelled.0 += c.0;
        relabelled.1 += c.1;
    }
    if params.component_cleanup {
        let supported = |c: u32, l: u8| {
            support.supports(
                c,
                l,
                params.part_support_points,
                params.part_support_fraction,
            )
        };
        let c = component_majority(
            &mut labels,
            &areas,
            &component,
            components,
            params.component_majority,
            supported,
        );
        relabelled.0 += c.0;
        relabelled.1 += c.1;
        protected_faces = c.2;
    }
    let (relabelled_faces, relabelled_area) = relabelled;
    let annotation = AnnotationAgreement::measure(&located, point_labels, &labels);

    Ok(FaceLabels {
        per_label_area: per_label_area(&labels, &areas),
        labels,
        relabelled_faces,
        relabelled_area,
        components,
        protected_faces,
        annotation,
    })
}

fn per_label_area(labels: &[u8], areas: &[f64]) -> Vec<(u8, f64)> {
    let mut sum = [0.0f64; 256];
    let mut seen = [false; 256];
    for (&l, &a) in labels.iter().zip(areas) {
        sum[l as usize] += a;
        seen[l as usize] = true;
    }
    (0..=255u8)
        .filter(|&l| seen[l as usize])
        .map(|l| (l, sum[l as usize]))
        .collect()
}

/// Components of the faces joined across manifold edges after welding vertices by exact
/// position. Returns
/// the component of each face (dense ids, numbered in face order) and their count.
pub(crate) fn face_components(mesh: &Mesh) -> (Vec<u32>, usize) {
    // Weld: -0.0 and 0.0 are the same position.
    let key = |v: &[f32; 3]| v.map(|c| if c == 0.0 { 0u32 } else { c.to_bits() });
    let mut order: Vec<u32> = (0..mesh.vertices.len() as u32).collect();
    order.sort_unstable_by_key(|&i| key(&mesh.vertices[i as usize]));
    let mut welded = vec![0u32; mesh.vertices.len()];
    let mut id = 0u32;
    for w in 0..order.len() {
        if w > 0
            && key(&mesh.vertices[order[w] as usize]) != key(&mesh.vertices[order[w - 1] as usize])
        {
            id += 1;
        }
        welded[order[w] as usize] = id;
    }

    let mut edges: Vec<(u64, u32)> = Vec::with_capacity(mesh.triangles.len() * 3);
    for (f, t) in mesh.triangles.iter().enumerate() {
        for (i, j) in [(0, 1), (1, 2), (2, 0)] {
            let (a, b) = (welded[t[i] as usize], welded[t[j] as usize]);
            if a != b {
                let (lo, hi) = (a.min(b) as u64, a.max(b) as u64);
                edges.push((lo << 32 | hi, f as u32));
            }
        }
    }
    edges.sort_unstable();

    let mut parent: Vec<u32> = (0..mesh.triangles.len() as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            let gp = parent[parent[x as usize] as usize];
            parent[x as usize] = gp;
            x = gp;
        }
        x
    }
    // Join faces only across manifold edges (exactly two faces): where two closed parts touch
    // along a shared edge line, that edge has four or more faces, and the parts stay apart.
    for run in edges.chunk_by(|x, y| x.0 == y.0) {
        if let [a, b] = run {
            let (ra, rb) = (find(&mut parent, a.1), find(&mut parent, b.1));
            if ra != rb {
                // The smaller root wins so the structure does not depend on the sort's tie order.
                let (lo, hi) = (ra.min(rb), ra.max(rb));
                parent[hi as usize] = lo;
            }
        }
    }
    let mut dense = vec![u32::MAX; mesh.triangles.len()];
    let mut out = Vec::with_capacity(mesh.triangles.len());
    let mut count = 0u32;
    for f in 0..mesh.triangles.len() as u32 {
        let root = find(&mut parent, f) as usize;
        if dense[root] == u32::MAX {
            dense[root] = count;
            count += 1;
        }
        out.push(dense[root]);
    }
    (out, count as usize)
}

/// Area-weighted majority label of every component (`None` for a component without area).
fn component_majorities(
    labels: &[u8],
    areas: &[f64],
    component: &[u32],
    components: usize,
) -> Vec<Option<u8>> {
    // (label, area) per component; components hold few labels, so a short list beats a map.
    let mut per: Vec<Vec<(u8, f64)>> = vec![Vec::new(); components];
    for ((&l, &a), &c) in labels.iter().zip(areas).zip(component) {
        let list = &mut per[c as usize];
        match list.iter_mut().find(|x| x.0 == l) {
            Some(x) => x.1 += a,
            None => list.push((l, a)),
        }
    }
    per.iter()
        .map(|list| {
            list.iter()
                .filter(|x| x.1 > 0.0)
                .min_by(|x, y| y.1.total_cmp(&x.1).then(x.0.cmp(&y.0)))
                .map(|x| x.0)
        })
        .collect()
}

/// The contact-zone rule of the module docs. Returns (faces changed, area changed).
#[allow(clippy::too_many_arguments)]
fn contact_cleanup(
    mesh: &Mesh,
    labels: &mut [u8],
    areas: &[f64],
    component: &[u32],
    components: usize,
    radius_m: f64,
    samples: usize,
    rng: &mut langshape_geometry::Rng,
) -> Result<(usize, f64), TransferError> {
    if components < 2 {
        return Ok((0, 0.0));
    }
    let majority = component_majorities(labels, areas, component, components);
    // One proximity tree per label, over surface samples of the components whose majority it
    // is: a face's foreign vote L is explained when the L-tree has a sample within the radius.
    let sampler = SurfaceSampler::new(mesh);
    let mut by_label: Vec<(u8, Vec<[f32; 3]>)> = Vec::new();
    for _ in 0..samples {
        let Some(s) = sampler.sample(rng) else { break };
        let Some(l) = majority[component[s.face as usize] as usize] else {
            continue;
        };
        let p = [s.point.x as f32, s.point.y as f32, s.point.z as f32];
        match by_label.iter_mut().find(|x| x.0 == l) {
            Some(x) => x.1.push(p),
            None => by_label.push((l, vec![p])),
        }
    }
    if by_label.len() < 2 {
        return Ok((0, 0.0));
    }
    let mut trees: Vec<(u8, Tree)> = Vec::with_capacity(by_label.len());
    for (l, pts) in &by_label {
        trees.push((*l, build_tree("contact samples", pts)?));
    }
    let r2 = (radius_m * radius_m) as f32;
    let original = labels.to_vec();
    let mut changed = (0usize, 0.0f64);
    for (f, t) in mesh.triangles.iter().enumerate() {
        let Some(own) = majority[component[f] as usize] else {
            continue;
        };
        let voted = original[f];
        if voted == own {
            continue;
        }
        let Some((_, tree)) = trees.iter().find(|x| x.0 == voted) else {
            continue;
        };
        // The nearest of the face's centroid and corners pulled slightly inwards (a corner
        // itself may be shared with the neighbour along a seam and prove nothing more).
        let (a, b, c) = (vertex(mesh, t[0]), vertex(mesh, t[1]), vertex(mesh, t[2]));
        let centroid = (a + b + c) / 3.0;
        let near = [
            centroid,
            centroid + (a - centroid) * 0.8,
            centroid + (b - centroid) * 0.8,
            centroid + (c - centroid) * 0.8,
        ]
        .iter()
        .any(|p| {
            tree.query(&[p.x as f32, p.y as f32, p.z as f32])
                .nearest_one::<SquaredEuclidean<f32>>()
                .execute()
                .distance
                <= r2
        });
        if near {
            labels[f] = own;
            changed.0 += 1;
            changed.1 += areas[f];
        }
    }
    Ok(changed)
}

/// Gives each component whose largest label covers at least `threshold` of its area that
/// label on every face but those of a label `supported` on the component (which the
/// annotation says is a part there, not a stray vote). Returns (faces changed, area changed,
/// faces left alone because their label is supported).
pub(crate) fn component_majority(
    labels: &mut [u8],
    areas: &[f64],
    component: &[u32],
    components: usize,
    threshold: f64,
    supported: impl Fn(u32, u8) -> bool,
) -> (usize, f64, usize) {
    // Counting sort of the faces by component.
    let mut start = vec![0usize; components + 1];
    for &c in component {
        start[c as usize + 1] += 1;
    }
    for i in 0..components {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut faces = vec![0u32; component.len()];
    for (f, &c) in component.iter().enumerate() {
        faces[fill[c as usize]] = f as u32;
        fill[c as usize] += 1;
    }

    let mut changed = (0usize, 0.0f64, 0usize);
    let mut label_area: Vec<(u8, f64)> = Vec::new();
    for c in 0..components {
        let group = &faces[start[c]..start[c + 1]];
        label_area.clear();
        let mut total = 0.0;
        for &f in group {
            let (l, a) = (labels[f as usize], areas[f as usize]);
            total += a;
            match label_area.iter_mut().find(|x| x.0 == l) {
                Some(x) => x.1 += a,
                None => label_area.push((l, a)),
            }
        }
        if label_area.len() < 2 || total <= 0.0 {
            continue;
        }
        let Some(&(major, major_area)) = label_area
            .iter()
            .min_by(|x, y| y.1.total_cmp(&x.1).then(x.0.cmp(&y.0)))
        else {
            continue;
        };
        if major_area / total >= threshold {
            for &f in group {
                let l = labels[f as usize];
                if l == major {
                    continue;
                }
                if supported(c as u32, l) {
                    changed.2 += 1;
                } else {
                    labels[f as usize] = major;
                    changed.0 += 1;
                    changed.1 += areas[f as usize];
                }
            }
        }
    }
    changed
}

/// Area-weighted fraction of faces where `predicted` equals `truth`. Faces missing from either
/// slice count as disagreements; a mesh without area gives 0.
pub fn area_agreement(mesh: &Mesh, predicted: &[u8], truth: &[u8]) -> f64 {
    let mut total = 0.0;
    let mut same = 0.0;
    for (f, t) in mesh.triangles.iter().enumerate() {
        // Not validated here, so an out-of-range index counts as zero area instead of panicking.
        let a = if t.iter().all(|&i| (i as usize) < mesh.vertices.len()) {
            mesh.triangle_area(*t)
        } else {
            0.0
        };
        total += a;
        if let (Some(p), Some(q)) = (predicted.get(f), truth.get(f))
            && p == q
        {
            same += a;
        }
    }
    if total > 0.0 { same / total } else { 0.0 }
}
