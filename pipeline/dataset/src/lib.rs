//! The langshape dataset application, in three rooms:
//!
//! * [`building`]: the manifest, the object catalog (sources), one step adapter per stage of
//!   the DAG over the domain-free engine, the run and finalize (`dataset.json`);
//! * [`publishing`]: the dataset card, the hubs' metadata, the label-quality report,
//!   `validate`, and [`reader`], the typed reader of a finished build through which
//!   everything downstream reads it;
//! * [`operating`]: scale-out, bench and throughput, preview, draft-corpus;
//!
//! and, shared by them, [`layout`] (the build folder's paths), [`error`] and [`output`]
//! ([`outln!`]). The dataset application compiles no model crate: the downstream sections of
//! a manifest are typed by the downstream application.

#![warn(missing_docs)]

pub mod building;
pub mod error;
pub mod layout;
pub mod operating;
pub mod output;
pub mod publishing;

// The modules under their earlier paths (`langshape_dataset::manifest::Manifest`, ...), so
// the other crates' imports and the moved modules' `crate::` paths stay valid.
pub use building::{catalog, commands, context, manifest, physical, run, steps};
pub use operating::{bench, corpus_draft, preview, scale_out, throughput};
pub use publishing::{card, card_columns, card_quality, hub, label_quality, reader, validate};

pub use context::{BuildContext, StepInput};
pub use error::DatasetError;
pub use output::StdoutClosed;
