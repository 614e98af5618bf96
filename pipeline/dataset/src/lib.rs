//! The langshape dataset application: manifests, the object catalog (sources), one step
//! adapter per stage of the DAG over the domain-free engine, finalize (`dataset.json` and the
//! dataset card), validate, preview, scale-out, bench, and [`reader`], the typed reader of a
//! finished build through which everything downstream reads it.

#![warn(missing_docs)]

/// `println!` that treats a closed stdout (`langshape status DIR | head`) as the reader being
/// done: it exits quietly with status 0 instead of panicking on the broken pipe. Work that
/// matters never depends on stdout: builds commit before they print their summary.
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout().lock(), $($arg)*) {
            $crate::stdout_failed(e);
        }
    }};
}

/// The cold path of [`outln!`]: a broken pipe ends the process quietly, any other error is
/// reported on stderr (output is best effort; the build's results are already on disk).
#[cold]
pub fn stdout_failed(e: std::io::Error) {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        std::process::exit(0);
    }
    eprintln!("langshape: cannot write to stdout: {e}");
}

pub mod bench;
pub mod card;
pub mod card_columns;
pub mod card_quality;
pub mod catalog;
pub mod commands;
pub mod context;
pub mod corpus_draft;
pub mod error;
pub mod hub;
pub mod label_quality;
pub mod layout;
pub mod manifest;
pub mod physical;
pub mod preview;
pub mod reader;
pub mod run;
pub mod scale_out;
pub mod steps;
pub mod throughput;
pub mod validate;

pub use context::{BuildContext, StepInput};
pub use error::DatasetError;
