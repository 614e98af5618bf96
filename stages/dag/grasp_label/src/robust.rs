//! Robust labels: one grasp executed K times under seeded perturbations of what a robot does
//! not know exactly (the grasp pose, friction, mass, centre of mass), as Dex-Net's robust
//! quality does. The share that holds is the grasp's robust success probability.
//!
//! Each worker keeps a perturbable copy of the scene's compiled model and one `MjData` that
//! owns it: a trial restores the copy's nominal values, applies its perturbation, swaps the
//! copy into the data and lets MuJoCo recompute the constants that depend on mass
//! (`mj_setConst`), so no model is compiled and no state is allocated per trial.

use langshape_geometry::Pose;
use langshape_geometry::rng::Rng;
use mujoco_rs::prelude::*;
use nalgebra::{Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::LabelError;
use crate::scene::TrialScene;
use crate::trial::TrialOutcome;

/// How many perturbed trials a grasp gets and how large the perturbations are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RobustParams {
    /// Perturbed trials per grasp (0: no robust labels, the columns stay empty).
    pub trials: u32,
    /// Largest offset of the grasp position along each grasp axis, metres.
    pub pose_m: f64,
    /// Largest rotation of the grasp frame about a random axis, radians.
    pub pose_rad: f64,
    /// Friction is scaled by a factor drawn from [1 - share, 1 + share].
    pub friction_share: f64,
    /// Mass (and with it the inertia) is scaled by a factor from [1 - share, 1 + share].
    pub mass_share: f64,
    /// Largest offset of the centre of mass along each object axis, metres.
    pub com_m: f64,
}

impl Default for RobustParams {
    fn default() -> Self {
        Self {
            trials: 8,
            pose_m: 0.003,
            pose_rad: 3f64.to_radians(),
            friction_share: 0.25,
            mass_share: 0.30,
            com_m: 0.003,
        }
    }
}

impl RobustParams {
    /// Checks the ranges; `field` names the offending key under `[grasp_label.robust]`.
    pub fn validate(&self) -> Result<(), LabelError> {
        let bad = |field: &'static str, value: f64| LabelError::Param {
            field,
            problem: format!("out of range: {value}"),
        };
        if self.trials > 256 {
            return Err(bad("robust.trials", f64::from(self.trials)));
        }
        for (field, value, hi) in [
            ("robust.pose_m", self.pose_m, 0.05),
            ("robust.pose_rad", self.pose_rad, 0.5),
            ("robust.friction_share", self.friction_share, 0.9),
            ("robust.mass_share", self.mass_share, 0.9),
            ("robust.com_m", self.com_m, 0.05),
        ] {
            if !(value.is_finite() && (0.0..=hi).contains(&value)) {
                return Err(bad(field, value));
            }
        }
        Ok(())
    }
}

/// One draw of the unknowns a robust trial perturbs.
#[derive(Debug, Clone, PartialEq)]
pub struct Perturbation {
    /// The executed grasp frame relative to the sampled one.
    pub grasp_from_executed: Pose,
    /// Factor on every geom's sliding friction.
    pub friction_scale: f64,
    /// Factor on the object's mass and inertia.
    pub mass_scale: f64,
    /// Offset of the object's centre of mass, object frame, metres.
    pub com_offset_m: [f64; 3],
}

impl Perturbation {
    /// The nominal trial: nothing perturbed.
    pub fn none() -> Self {
        Self {
            grasp_from_executed: Pose::identity(),
            friction_scale: 1.0,
            mass_scale: 1.0,
            com_offset_m: [0.0; 3],
        }
    }

    /// Draws one perturbation: uniform offsets per axis, a uniform angle about a uniformly
    /// random axis, uniform factors. The draw order is fixed (it is part of the dataset).
    pub fn draw(rng: &mut Rng, p: &RobustParams) -> Self {
        let mut sym = |half: f64| rng.range(-half, half);
        let t = [sym(p.pose_m), sym(p.pose_m), sym(p.pose_m)];
        let angle = sym(p.pose_rad);
        let friction_scale = 1.0 + sym(p.friction_share);
        let mass_scale = 1.0 + sym(p.mass_share);
        let com_offset_m = [sym(p.com_m), sym(p.com_m), sym(p.com_m)];
        let axis = Unit::new_normalize(Vector3::from(rng.unit_vector()));
        Self {
            grasp_from_executed: Pose::from_parts(
                Translation3::new(t[0], t[1], t[2]),
                UnitQuaternion::from_axis_angle(&axis, angle),
            ),
            friction_scale,
            mass_scale,
            com_offset_m,
        }
    }
}

/// The K perturbed trials of one grasp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RobustOutcome {
    /// Trials run.
    pub trials: u32,
    /// Trials that held the object.
    pub successes: u32,
}

impl RobustOutcome {
    /// successes / trials, `None` without trials.
    pub fn probability(&self) -> Option<f64> {
        (self.trials > 0).then(|| f64::from(self.successes) / f64::from(self.trials))
    }
}

/// A worker's perturbable model, its simulation state and the nominal values a perturbation
/// starts from.
pub struct RobustWorker {
    data: MjData<Box<MjModel>>,
    /// The copy not in use (always `Some` between trials).
    spare: Option<Box<MjModel>>,
    friction: Vec<[f64; 3]>,
    mass_kg: f64,
    inertia: [f64; 3],
    com_m: [f64; 3],
}

impl std::fmt::Debug for RobustWorker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobustWorker")
            .field("mass_kg", &self.mass_kg)
            .finish_non_exhaustive()
    }
}

impl TrialScene {
    /// A worker for [`Self::run_perturbed`]: two copies of the compiled model (one in use,
    /// one being perturbed) and one simulation state.
    pub fn robust_worker(&self) -> Result<RobustWorker, LabelError> {
        let model = self.model();
        let body = self.ids.object_body;
        let data = MjData::try_new(Box::new(model.clone()))
            .map_err(|e| LabelError::Data(format!("{e:?}")))?;
        Ok(RobustWorker {
            data,
            spare: Some(Box::new(model.clone())),
            friction: model.geom_friction().to_vec(),
            mass_kg: model.body_mass()[body],
            inertia: model.body_inertia()[body],
            com_m: model.body_ipos()[body],
        })
    }

    /// One trial of the grasp `object_from_grasp` under `p`: the gripper executes
    /// `object_from_grasp * p.grasp_from_executed` on the perturbed object.
    pub fn run_perturbed(
        &self,
        w: &mut RobustWorker,
        object_from_grasp: &Pose,
        open_width_m: f64,
        p: &Perturbation,
    ) -> Result<TrialOutcome, LabelError> {
        let body = self.ids.object_body;
        let mut m = w
            .spare
            .take()
            .ok_or_else(|| LabelError::Data("robust worker lost its model copy".into()))?;
        for (dst, src) in m.geom_friction_mut().iter_mut().zip(&w.friction) {
            // Torsion scales with the friction: the patch's lever-arm torsion does through the
            // sliding coefficient, and an extra torsional coefficient (condim 4) with it.
            *dst = [src[0] * p.friction_scale, src[1] * p.friction_scale, src[2]];
        }
        m.body_mass_mut()[body] = w.mass_kg * p.mass_scale;
        m.body_inertia_mut()[body] = w.inertia.map(|i| i * p.mass_scale);
        m.body_ipos_mut()[body] = [0, 1, 2].map(|k| w.com_m[k] + p.com_offset_m[k]);
        w.spare = Some(
            w.data
                .try_swap_model(m)
                .map_err(|e| LabelError::Data(format!("{e:?}")))?,
        );
        // Body masses enter the constraint regularisation through constants MuJoCo derives
        // at compile time; recompute them for the perturbed mass.
        w.data.set_const();
        let executed = object_from_grasp * p.grasp_from_executed;
        Ok(self.run_trial(&mut w.data, &executed, open_width_m))
    }

    /// The K trials of one grasp, under `perturbations` (drawn by the caller from the
    /// grasp's own seed, so the result does not depend on which worker runs it).
    pub fn run_robust(
        &self,
        w: &mut RobustWorker,
        object_from_grasp: &Pose,
        open_width_m: f64,
        perturbations: &[Perturbation],
    ) -> Result<RobustOutcome, LabelError> {
        let mut out = RobustOutcome::default();
        for p in perturbations {
            out.trials += 1;
            if self
                .run_perturbed(w, object_from_grasp, open_width_m, p)?
                .success
            {
                out.successes += 1;
            }
        }
        Ok(out)
    }
}
