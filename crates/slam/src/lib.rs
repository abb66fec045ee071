//! # cogmap-slam
//!
//! cogmap's in-process pipeline (view + attractor + experience map), evaluation and firing-rate figures.
#![deny(missing_docs)]

pub mod eval;
pub mod figures;
mod record;

pub use record::{
    ExperienceRecord, GroundTruthSample, LinkRecord, NeuralFrame, PhaseRecord, PhaseSet, RunRecord, Snapshot,
};
