//! The grounding model on a build: its examples, one network over the three methods, the
//! training loop and the paper's evaluation tables.

pub mod data;
pub mod eval;
pub mod loaded;
pub mod net;
pub mod train;

pub use data::*;
pub use loaded::*;
pub use net::*;
pub use train::*;
