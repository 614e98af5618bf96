//! Operating builds: scale-out on Slurm and Kubernetes, `bench` and end-to-end throughput,
//! `preview` of one object's scene, and `draft-corpus` for the words a build lacks.

pub mod bench;
pub mod corpus_draft;
pub mod preview;
pub mod scale_out;
pub mod throughput;
