//! Evaluation: detector handles turned into physical grasps, and (to come)
//! labels, metrics, experiments and the nightly gate.

pub mod experiments;
pub mod grasp;
pub mod label;
pub mod metrics;
pub mod nightly;
pub mod plots;
pub mod report;
pub mod run;
pub mod rundir;
pub mod summary;
