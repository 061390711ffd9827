//! Published grasp detectors other than the paper's, run in the same harness
//! on the same frames, hand, labels and physics, so they can be compared.

pub mod pas_platt;

/// Which detector a command runs.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    clap::ValueEnum,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum DetectorKind {
    /// Kundu & Kumar's edge-based handles (the paper).
    #[default]
    Edge,
    /// Pas & Platt's geometric grasp-pose detection (the paper's baseline).
    #[value(name = "pas_platt")]
    PasPlatt,
    /// A detector of your own, run through the external-detector protocol
    /// (`--detector-cmd`) or read from a grasps file (`eval --grasps`).
    External,
}
