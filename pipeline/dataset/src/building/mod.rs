//! Building a dataset: the manifest (parsing, validation, its reference), the catalog of
//! objects, one step adapter per DAG stage, and the run that executes them and finalizes the
//! build, with the commands behind `build`, `plan`, `status`, `finalize` and `source`.

pub mod catalog;
pub mod commands;
pub mod context;
pub mod defaults;
pub mod manifest;
pub mod physical;
pub mod reference;
pub mod run;
pub mod steps;
