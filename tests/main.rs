//! The end-to-end tests as one binary: each file beside this one is a module of it, so the
//! release test build links one executable for them instead of one per file (linking the
//! whole stack each time was minutes of CI), and the test harness schedules all of them on
//! every thread together.

// Helpers outside #[test] functions (tests/support) count as non-test code to clippy.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod support;

mod architecture;
mod bad_input;
mod crash_resume;
mod dataset;
mod disk_full;
mod doc_paths;
mod e2e;
mod fuzz_parsers;
mod grasp_bench_e2e;
mod grasp_label_e2e;
mod ground_e2e;
mod grounding_e2e;
mod integrity;
mod language_e2e;
mod manifest_reference;
mod preview_e2e;
mod scorer_e2e;
mod secrets;
mod user_categories;
