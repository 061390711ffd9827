//! The baseline of the paper's Table 2: Pas & Platt's grasp-pose detection
//! (ISRR 2015, "Using geometry to detect grasp poses in 3D point clouds"),
//! its geometric stages as the paper and the public GPD code describe them.
//! It shares the frame's cloud, normals and support model with the edge
//! detector, and the hand; nothing else.
//!
//! Stages, as `candidates.csv` counts them for this detector:
//! 1. **Hypotheses**: points sampled uniformly (seeded) from the cloud above
//!    the support; at each a Taubin quadric over a fixed radius gives the
//!    Darboux frame; the hand, its approach the inward normal turned about
//!    the curvature axis, is placed where neither finger nor the hand's base
//!    meets a point and points lie between the fingers, then pushed as far
//!    onto the object as stays free.
//! 2. **Antipodal**: the points between the fingers hold a "full" antipodal
//!    grasp (at least `min_viable` extremal points on each side whose normals
//!    lie within the friction cone of the closing direction, overlapping);
//!    "half" (one side only) is recorded as a rejection.
//! 3. **Handles**: antipodal grasps with at least `min_inliers` others aligned
//!    with them (axes within 12 deg, positions within 5 cm, offsets across the
//!    axis within 5 mm: GPD's clustering), ranked by how many.
//!
//! Views: `eval` gives the baseline the one frame the edge detector sees.
//! There its full antipodal test passes almost nothing: two opposite faces
//! of a convex object cannot both face one camera, and where a curved
//! surface turns away the normals seen stop short of the friction cone.
//! Pas & Platt's experiments fused two views; [`PasPlatt::detect_views`]
//! does so for calibrated frames (hands in the first view's frame).
//!
//! Departures: GPD voxelises the cloud at 3 mm; here the organized cloud is
//! read every `voxel_size` on the grid. The SVM / CNN classifier that follows
//! these stages in GPD is not part of the comparison (the paper compares the
//! geometric stages).

pub mod hand_search;
pub mod handles;
pub mod quadric;

use crate::detector::cloud::{Cloud, build_cloud};
use crate::detector::support::{Support, find_support, named_support};
use crate::detector::{Candidate, DetectorConfig};
use crate::gripper::GripperModel;
use crate::sensor::Frame;
use hand_search::View;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Every parameter of the baseline, with GPD's or the paper's value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PasPlattConfig {
    /// Seed of the point sampling. (default: 0)
    pub seed: u64,
    /// Points sampled from the cloud above the support. GPD's example
    /// configuration samples 30 before its classifier; the hypothesis stage
    /// alone needs more to cover a cluttered frame. (default: 200)
    pub num_samples: usize,
    /// Radius of the neighbourhood the quadric is fitted to (m). (GPD: 0.01)
    pub nn_radius: f64,
    /// Hand orientations about the curvature axis, over [-90, 90) deg. (GPD: 8)
    pub num_orientations: usize,
    /// Finger placements along the closing direction. (GPD: 10)
    pub num_finger_placements: usize,
    /// How far past the sample the fingertips first go (m). (GPD: 0.01)
    pub init_bite: f64,
    /// Step by which the hand is pushed further onto the object (m). (GPD: 0.005)
    pub deepen_step: f64,
    /// Half-angle of the friction cone of the antipodal test (deg). (GPD: 20)
    pub friction_deg: f64,
    /// Points each side needs for a full antipodal grasp. (GPD: 6)
    pub min_viable: usize,
    /// Points within this of the extreme along the closing direction are
    /// contact candidates (m). (GPD: 0.003)
    pub extremal_thresh: f64,
    /// A handle needs this many aligned antipodal grasps besides itself;
    /// 0 makes every antipodal grasp a handle (GPD's example configuration).
    /// (default: 3)
    pub min_inliers: usize,
    /// Grid step at which the cloud is read, on the surface (m). (GPD: 0.003)
    pub voxel_size: f64,
    /// Points within this of the support plane (or below it) are not sampled (m). (default: 0.01)
    pub support_distance: f64,
}

impl Default for PasPlattConfig {
    fn default() -> Self {
        PasPlattConfig {
            seed: 0,
            num_samples: 200,
            nn_radius: 0.01,
            num_orientations: 8,
            num_finger_placements: 10,
            init_bite: 0.01,
            deepen_step: 0.005,
            friction_deg: 20.0,
            min_viable: 6,
            extremal_thresh: 0.003,
            min_inliers: 3,
            voxel_size: 0.003,
            support_distance: 0.01,
        }
    }
}

impl PasPlattConfig {
    /// Reads and validates a TOML file (missing fields take their defaults).
    pub fn from_file(path: &std::path::Path) -> crate::error::Result<PasPlattConfig> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| crate::Error::input(path, format!("cannot read: {e}")))?;
        Self::from_toml(&text).map_err(|m| crate::Error::input(path, m))
    }

    /// A config from TOML text, checked as [`PasPlattConfig::from_file`] does.
    pub fn from_toml(text: &str) -> Result<PasPlattConfig, String> {
        let config: PasPlattConfig =
            toml::from_str(text).map_err(|e| crate::gripper::one_line(&e.to_string()))?;
        config.validate()?;
        Ok(config)
    }

    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("nn_radius", self.nn_radius),
            ("init_bite", self.init_bite),
            ("deepen_step", self.deepen_step),
            ("friction_deg", self.friction_deg),
            ("extremal_thresh", self.extremal_thresh),
            ("voxel_size", self.voxel_size),
            ("support_distance", self.support_distance),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be positive, got {v}"));
            }
        }
        if self.num_samples == 0 || self.num_orientations == 0 || self.num_finger_placements < 2 {
            return Err(
                "num_samples and num_orientations must be >= 1, num_finger_placements >= 2".into(),
            );
        }
        Ok(())
    }
}

/// The baseline's answer for one frame.
#[derive(Clone, Debug)]
pub struct PasPlattDetection {
    /// All hypotheses: the handles by rank first, then the rest by id.
    pub candidates: Vec<Candidate>,
    pub cloud: Cloud,
    pub support: Option<Support>,
    pub total_ms: f64,
}

/// The baseline detector: its configuration and the hand.
#[derive(Clone, Debug)]
pub struct PasPlatt {
    pub config: PasPlattConfig,
    pub hand: GripperModel,
}

impl PasPlatt {
    pub fn new(config: PasPlattConfig, hand: GripperModel) -> PasPlatt {
        PasPlatt { config, hand }
    }

    pub fn detect(&self, frame: &Frame) -> PasPlattDetection {
        self.detect_views(frame, &[])
            .expect("one view needs no camera pose")
    }

    /// The baseline on `first` fused with more views of the same scene (as
    /// Pas & Platt's experiments fused two): hands in `first`'s camera frame,
    /// the support found in `first`. Every frame needs its camera pose
    /// (`world_from_camera`) once there is more than one.
    pub fn detect_views(&self, first: &Frame, more: &[Frame]) -> Result<PasPlattDetection, String> {
        let start = Instant::now();
        // The clouds and support as the edge detector builds them.
        let shared = DetectorConfig::default();
        let pose = |f: &Frame, k: usize| {
            f.world_from_camera
                .ok_or_else(|| format!("view {k} has no camera pose to fuse it by"))
        };
        let first_from_world = match more.is_empty() {
            true => nalgebra::Isometry3::identity(),
            false => pose(first, 0)?.inverse(),
        };
        let cloud = build_cloud(first, &shared);
        let others: Vec<Cloud> = more.iter().map(|f| build_cloud(f, &shared)).collect();
        let mut views = vec![View {
            cloud: &cloud,
            first_from_view: nalgebra::Isometry3::identity(),
        }];
        for (k, (f, c)) in more.iter().zip(&others).enumerate() {
            views.push(View {
                cloud: c,
                first_from_view: first_from_world * pose(f, k + 1)?,
            });
        }
        let support = match first.support_plane {
            Some(plane) => Some(named_support(&cloud, plane, &shared)),
            None => find_support(&cloud, &shared),
        };
        let samples = hand_search::sample_points(&views, support.as_ref(), &self.config);
        let grasps: Vec<hand_search::Grasp> = samples
            .iter()
            .flat_map(|&s| {
                hand_search::search_hands(&views, s, support.as_ref(), &self.hand, &self.config)
            })
            .collect();
        let candidates = handles::rank(&cloud, grasps, &self.hand, &self.config);
        Ok(PasPlattDetection {
            candidates,
            cloud,
            support,
            total_ms: start.elapsed().as_secs_f64() * 1e3,
        })
    }
}

/// The colour image with the top five handles' closing axes (yellow) and rank.
pub fn overlay(frame: &Frame, d: &PasPlattDetection) -> crate::sensor::canvas::Canvas {
    let mut canvas = crate::sensor::canvas::Canvas::from_frame(frame);
    let handles = d.candidates.iter().filter(|c| c.rank.is_some()).take(5);
    crate::detector::overlay::closing_axes(&mut canvas, &d.cloud.intrinsics, handles);
    canvas
}
