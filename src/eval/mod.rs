//! Evaluation: detector handles turned into physical grasps (`grasp`), their
//! analytic labels (`label`), the run over a suite (`run`) and its rows and
//! summary (`summary`), the report and plots, experiments from a run's rows
//! (`experiments`: ablation, weight sweep), the nightly gate (`nightly`),
//! clutter removal (`clear`: rounds of grasps on a world that carries over),
//! paired tests and their power (`paired`), seed stability (`stability`),
//! rates with intervals (`metrics`) and run folders (`rundir`).

pub mod checkpoint;
pub mod clear;
pub mod compare;
pub mod engines;
pub mod experiments;
pub mod grasp;
pub mod label;
pub mod merge;
pub mod metrics;
pub mod nightly;
pub mod paired;
pub mod plots;
pub mod replay;
pub mod report;
pub mod run;
pub mod rundir;
pub mod stability;
pub mod summary;
