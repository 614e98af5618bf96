//! The langshape downstream application: the paper's models trained, evaluated and used on
//! a finished build, which it reads only through `langshape_dataset::reader`.
//!
//! * [`grounding`]: `train-grounding` and `eval` (Tables I / II / III);
//! * [`ground`]: `ground`, the grounding model on any cloud;
//! * [`scorer`]: `train-scorer` and `eval-scorer`;
//! * [`grasp`]: `grasp`, part-aware detection on one cloud;
//! * [`benchmark`]: `benchmark-grasping`, the paper's Table IV in MuJoCo;
//! * [`agreement`]: `label-agreement`, the build's grasps re-executed in a second setup;
//! * below them: [`input`] (what every command is given), [`sections`] (the manifest's
//!   downstream sections, typed here), [`scoring`] (the scorers and grounders the detector
//!   plugs in), [`sim`] (executing grasps in MuJoCo) and [`detected`] (the detector's
//!   candidates as scorer examples).

#![warn(missing_docs)]

pub mod agreement;
pub mod benchmark;
pub mod detected;
pub mod grasp;
pub mod ground;
pub mod grounding;
pub mod input;
pub mod scorer;
pub mod scoring;
pub mod sections;
pub mod sim;
