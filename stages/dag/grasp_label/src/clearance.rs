//! Pieces cut where the sampled grasps meet them. The sampler cleared every grasp's open hand
//! against the mesh itself, so a piece that the hand at its grasp pose sinks into deeper than
//! the trial's penetration tolerance stands proud of the mesh right there: the trial would
//! call the grasp an initial penetration for the decomposition's sake, not the grasp's. The
//! protrusion bound (`crate::protrusion`) leaves thin open sheets (a lamp's shade) up to 2 cm
//! proud, because cutting every piece that far would cost too many pieces; here only the
//! pieces a grasp meets are cut, each in two through its middle, and the scene recompiled,
//! round by round, until no grasp meets one, a round cuts nothing, or the rounds are spent.

use langshape_geometry::Mesh;
use langshape_geometry::Pose;
use langshape_geometry::gripper::GripperConfig;

use crate::decompose::Decomposition;
use crate::error::LabelError;
use crate::params::LabelParams;
use crate::protrusion::MeshProbe;
use crate::scene::TrialScene;

/// What the cuts for one object's sampled grasps did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Clearance {
    /// Grasps whose open hand met a piece before any cut.
    pub grasps_met: u32,
    /// Grasps whose open hand still meets a piece after the cuts (their trials report an
    /// initial penetration).
    pub grasps_still_met: u32,
    /// Pieces cut in two.
    pub cuts: u32,
}

/// The grasps (by index) whose open hand meets a piece, and the pieces met, ascending.
fn met_by(
    scene: &TrialScene,
    grasps: &[(Pose, f64)],
) -> Result<(Vec<usize>, Vec<usize>), LabelError> {
    let mut data = scene.make_data()?;
    let mut grasps_met = Vec::new();
    let mut pieces = Vec::new();
    for (i, (pose, open_width_m)) in grasps.iter().enumerate() {
        let met = scene.pieces_met(&mut data, pose, *open_width_m);
        if !met.is_empty() {
            grasps_met.push(i);
            pieces.extend(met);
        }
    }
    pieces.sort_unstable();
    pieces.dedup();
    Ok((grasps_met, pieces))
}

/// Compiles the object's trial scene for the sampled `grasps` (object-frame grasp pose and
/// opening, metres), first cutting, for `params.clearance_rounds` rounds at most, every piece
/// of `d` the open hand of one of them sinks into (see the module note). The pieces stay at
/// most twice `vhacd.max_convex_hulls`. Returns the decomposition the scene was compiled
/// from, the scene and what the cuts did. Deterministic: the pieces met do not depend on the
/// grasps' order, and they are cut from the last to the first.
pub fn clear_sampled_grasps(
    mesh: &Mesh,
    d: Decomposition,
    mass_kg: f64,
    gripper: &GripperConfig,
    params: &LabelParams,
    grasps: &[(Pose, f64)],
) -> Result<(Decomposition, TrialScene, Clearance), LabelError> {
    clear_grasps_with(mesh, d, params, grasps, &|d| {
        TrialScene::new(d, mass_kg, gripper, params)
    })
}

/// [`clear_sampled_grasps`] for any scene `compile` makes of a decomposition (one on a
/// table, [`TrialScene::on_table`], for the grasps of a placement's view).
pub fn clear_grasps_with(
    mesh: &Mesh,
    mut d: Decomposition,
    params: &LabelParams,
    grasps: &[(Pose, f64)],
    compile: &dyn Fn(&Decomposition) -> Result<TrialScene, LabelError>,
) -> Result<(Decomposition, TrialScene, Clearance), LabelError> {
    let mut scene = compile(&d)?;
    let mut out = Clearance::default();
    if params.clearance_rounds == 0 || grasps.is_empty() {
        return Ok((d, scene, out));
    }
    let Some(probe) = MeshProbe::new(&mesh.vertices, &mesh.triangles) else {
        return Ok((d, scene, out));
    };
    let budget = 2 * params.vhacd.max_convex_hulls as usize;
    let mut uncuttable = vec![false; d.pieces.len()];
    let (grasps_met, mut pieces) = met_by(&scene, grasps)?;
    out.grasps_met = grasps_met.len() as u32;
    out.grasps_still_met = out.grasps_met;
    for _ in 0..params.clearance_rounds {
        if pieces.is_empty() {
            break;
        }
        let mut cut = false;
        for &k in pieces.iter().rev() {
            if uncuttable[k] || d.pieces.len() >= budget {
                continue;
            }
            match probe.split(&d.pieces[k]) {
                Some([a, b]) => {
                    d.pieces[k] = a;
                    d.pieces.insert(k + 1, b);
                    uncuttable.insert(k + 1, false);
                    out.cuts += 1;
                    cut = true;
                }
                None => uncuttable[k] = true,
            }
        }
        if !cut {
            break;
        }
        scene = compile(&d)?;
        let (still, next) = met_by(&scene, grasps)?;
        out.grasps_still_met = still.len() as u32;
        pieces = next;
    }
    Ok((d, scene, out))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::decompose::{hull_of, mesh_signed_volume_m3};
    use crate::scene::mass_from_density;
    use crate::test_meshes::notched_block;
    use crate::trial::FailureReason;
    use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
    use parry3d::math::Vector;

    /// The mesh as one piece: its whole convex hull.
    fn one_hull(mesh: &Mesh) -> Decomposition {
        let points: Vec<Vector> = mesh
            .vertices
            .iter()
            .map(|p| Vector::new(p[0], p[1], p[2]))
            .collect();
        Decomposition {
            pieces: vec![hull_of(&points).unwrap()],
            mesh_volume_m3: mesh_signed_volume_m3(mesh).abs(),
            max_protrusion_m: None,
        }
    }

    /// A top-down grasp (approach -y) closing along +x, origin at `at` (metres).
    fn top_down(at: [f64; 3]) -> Pose {
        let (x, y) = (-Vector3::y(), Vector3::x());
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, x.cross(&y)]));
        Pose::from_parts(
            Translation3::new(at[0], at[1], at[2]),
            UnitQuaternion::from_rotation_matrix(&r),
        )
    }

    /// The notched block's right tooth, gripped with the left finger down in the notch. The
    /// 2.7 cm opening centred at x = 4.85 cm puts the left finger (1 cm thick) at x = 2.5-3.5
    /// cm, its end (1 cm past the origin at y = 5.35 cm) at y = 4.35 cm, where the notch is
    /// 2 (4.35 - 3.5) / 1.5 = 1.13 cm wide: 0.67 mm from either wall, clear of the mesh. The
    /// block's one hull covers the notch, so the finger sinks 6.5 mm into it.
    fn finger_in_the_notch() -> (Pose, f64) {
        (top_down([0.0485, 0.0535, 0.01]), 0.027)
    }

    fn notched_mesh() -> Mesh {
        let (v, t) = notched_block();
        Mesh::new(v, t)
    }

    #[test]
    fn a_grasp_clear_of_the_mesh_is_no_longer_an_initial_penetration_after_the_cuts() {
        let (mesh, params, gripper) = (
            notched_mesh(),
            LabelParams::default(),
            GripperConfig::default(),
        );
        let d = one_hull(&mesh);
        let mass = mass_from_density(&d, 500.0);
        let grasp = finger_in_the_notch();
        let before = TrialScene::new(&d, mass, &gripper, &params).unwrap();
        let mut data = before.make_data().unwrap();
        assert_eq!(before.pieces_met(&mut data, &grasp.0, grasp.1), vec![0]);
        let out = before.run_trial(&mut data, &grasp.0, grasp.1);
        assert_eq!(out.failure, Some(FailureReason::InitialPenetration));

        let (cleared, scene, c) =
            clear_sampled_grasps(&mesh, d.clone(), mass, &gripper, &params, &[grasp]).unwrap();
        assert_eq!((c.grasps_met, c.grasps_still_met), (1, 0), "{c:?}");
        assert!(c.cuts >= 1 && cleared.pieces.len() > 1, "{c:?}");
        let mut data = scene.make_data().unwrap();
        assert!(scene.pieces_met(&mut data, &grasp.0, grasp.1).is_empty());
        let out = scene.run_trial(&mut data, &grasp.0, grasp.1);
        assert_ne!(
            out.failure,
            Some(FailureReason::InitialPenetration),
            "{out:?}"
        );
        // The cuts keep the solid: the pieces' volumes add up to the block's within 1%.
        let volume: f64 = cleared.pieces.iter().map(|p| p.volume_m3).sum();
        assert!(
            (volume - d.mesh_volume_m3).abs() < 0.01 * d.mesh_volume_m3,
            "{volume}"
        );
        // Without rounds nothing is cut: the check can fail.
        let off = LabelParams {
            clearance_rounds: 0,
            ..params
        };
        let (kept, _, c) = clear_sampled_grasps(&mesh, d, mass, &gripper, &off, &[grasp]).unwrap();
        assert_eq!((kept.pieces.len(), c.cuts), (1, 0));
    }

    #[test]
    fn a_finger_inside_the_solid_stays_an_initial_penetration() {
        let mesh = langshape_geometry::shapes::box_mesh([0.025; 3]);
        let (params, gripper) = (LabelParams::default(), GripperConfig::default());
        let d = one_hull(&mesh);
        let mass = mass_from_density(&d, 500.0);
        // A 3 cm opening on a 5 cm cube: both fingers start 1 cm inside it.
        let grasp = (top_down([0.0, 0.0, 0.0]), 0.03);
        let (cleared, scene, c) =
            clear_sampled_grasps(&mesh, d, mass, &gripper, &params, &[grasp]).unwrap();
        assert_eq!((c.grasps_met, c.grasps_still_met), (1, 1), "{c:?}");
        assert!(cleared.pieces.len() <= 2 * params.vhacd.max_convex_hulls as usize);
        let mut data = scene.make_data().unwrap();
        let out = scene.run_trial(&mut data, &grasp.0, grasp.1);
        assert_eq!(out.failure, Some(FailureReason::InitialPenetration));
    }
}
