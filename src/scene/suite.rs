//! Scene suites (`scenes/*.toml`): a seed and groups of scenes. Scene N of a
//! suite is a pure function of the suite file and N.

use super::objects;
use crate::error::{Error, Result};
use crate::geometry::splitmix64;
use crate::gripper::GripperModel;
use crate::sensor::camera::CameraPreset;
use crate::sensor::noise::NoiseModel;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How a group's objects are placed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// One object, in one of its resting poses, random yaw.
    Single,
    /// Dropped from 0.1-0.3 m with random orientation into a temporary box, settled, box removed, settled again.
    Pile,
    /// Upright, random yaw, rejection-sampled free of overlap.
    Packed,
    /// As a pile, into a bin whose walls stay.
    Bin,
}

/// What the objects stand on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Support {
    #[default]
    Table,
    Bin,
}

/// A number of objects: exactly `n`, or uniformly in `[lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Count {
    Exactly(usize),
    Range([usize; 2]),
}

impl Count {
    pub fn bounds(&self) -> (usize, usize) {
        match *self {
            Count::Exactly(n) => (n, n),
            Count::Range([lo, hi]) => (lo, hi),
        }
    }
}

fn default_scenes() -> usize {
    1
}
fn default_camera() -> String {
    "kinect_v1".into()
}
fn default_distance() -> [f64; 2] {
    [0.5, 0.8]
}
fn default_polar() -> [f64; 2] {
    [0.0, 40.0]
}
fn default_gripper() -> String {
    "franka_hand".into()
}

/// A group of scenes drawn the same way.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Group {
    pub mode: Mode,
    /// How many scenes of the suite this group makes. (default: 1)
    #[serde(default = "default_scenes")]
    pub scenes: usize,
    /// Objects per scene: a number or [lo, hi].
    pub objects: Count,
    /// Object names, "paper" (the ten analogues) or "primitives" (random blocks).
    pub object_set: Vec<String>,
    /// Camera preset. (default: kinect_v1)
    #[serde(default = "default_camera")]
    pub camera: String,
    /// Camera distance from the workspace centre (m). (default: [0.5, 0.8])
    #[serde(default = "default_distance")]
    pub camera_distance: [f64; 2],
    /// Camera angle from vertical (deg). (default: [0, 40])
    #[serde(default = "default_polar")]
    pub camera_polar_deg: [f64; 2],
    /// Sensor noise. (default: none)
    #[serde(default)]
    pub noise: NoiseModel,
    /// Gripper preset. (default: franka_hand)
    #[serde(default = "default_gripper")]
    pub gripper: String,
    /// Table or bin. (default: table; bin mode needs bin)
    #[serde(default)]
    pub support: Option<Support>,
}

impl Group {
    pub fn support(&self) -> Support {
        self.support.unwrap_or(if self.mode == Mode::Bin {
            Support::Bin
        } else {
            Support::Table
        })
    }

    /// The object set with "paper" expanded.
    pub fn candidates(&self) -> Vec<String> {
        let mut out = Vec::new();
        for name in &self.object_set {
            if name == "paper" {
                out.extend(objects::paper_objects().into_iter().map(|o| o.name));
            } else {
                out.push(name.clone());
            }
        }
        out
    }

    fn validate(&self, at: &str) -> Result<(), String> {
        let (lo, hi) = self.objects.bounds();
        if lo == 0 || hi < lo {
            return Err(format!(
                "{at}.objects: needs at least one object (and lo <= hi), got {:?}",
                self.objects
            ));
        }
        if hi > MAX_OBJECTS {
            return Err(format!(
                "{at}.objects: at most {MAX_OBJECTS} objects per scene, got {hi}"
            ));
        }
        if self.mode == Mode::Single && hi != 1 {
            return Err(format!(
                "{at}.objects: single mode places exactly one object"
            ));
        }
        if self.scenes == 0 {
            return Err(format!("{at}.scenes: must be at least 1"));
        }
        if self.object_set.is_empty() {
            return Err(format!("{at}.object_set: is empty"));
        }
        for name in &self.object_set {
            if name != "paper" && name != objects::PRIMITIVES && objects::by_name(name).is_none() {
                let known: Vec<String> = objects::paper_objects()
                    .into_iter()
                    .map(|o| o.name)
                    .collect();
                return Err(format!(
                    "{at}.object_set: unknown object '{name}' (known: paper, primitives, {})",
                    known.join(", ")
                ));
            }
        }
        if CameraPreset::by_name(&self.camera).is_none() {
            return Err(format!(
                "{at}.camera: unknown camera preset '{}' (known: kinect_v1, realsense_d435)",
                self.camera
            ));
        }
        if GripperModel::preset(&self.gripper).is_none() {
            return Err(format!(
                "{at}.gripper: unknown gripper preset '{}' (known: franka_hand, robotiq_2f85)",
                self.gripper
            ));
        }
        let [d0, d1] = self.camera_distance;
        if !(d0 > 0.2 && d1 >= d0 && d1 < 3.0) {
            return Err(format!(
                "{at}.camera_distance: must satisfy 0.2 < lo <= hi < 3 m, got {:?}",
                self.camera_distance
            ));
        }
        let [p0, p1] = self.camera_polar_deg;
        if !(p0 >= 0.0 && p1 >= p0 && p1 <= 80.0) {
            return Err(format!(
                "{at}.camera_polar_deg: must satisfy 0 <= lo <= hi <= 80, got {:?}",
                self.camera_polar_deg
            ));
        }
        self.noise.validate(&format!("{at}.noise"))?;
        if self.mode == Mode::Bin && self.support == Some(Support::Table) {
            return Err(format!("{at}.support: bin mode needs support = \"bin\""));
        }
        Ok(())
    }
}

/// A scene suite.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Suite {
    pub name: String,
    pub seed: u64,
    pub groups: Vec<Group>,
    /// sha256 of the suite file's text: which scenes a run saw, for the
    /// nightly gate (not a key of the file).
    #[serde(skip)]
    pub sha256: String,
}

/// The most objects a scene may hold: a 60-object pile settles (in minutes),
/// at 100 MuJoCo 2.2 cannot allocate the scene's data.
pub const MAX_OBJECTS: usize = 60;

/// The most scenes a suite may hold (a run's memory is proportional to it).
pub const MAX_SCENES: usize = 100_000;

impl Suite {
    pub fn from_file(path: &Path) -> Result<Suite> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::input(path, format!("cannot read: {e}")))?;
        Self::from_toml(&text).map_err(|m| Error::input(path, m))
    }

    pub fn from_toml(text: &str) -> Result<Suite, String> {
        let mut suite: Suite =
            toml::from_str(text).map_err(|e| crate::gripper::one_line(&e.to_string()))?;
        if suite.groups.is_empty() {
            return Err("groups: a suite needs at least one group".into());
        }
        let mut total = 0usize;
        for (k, g) in suite.groups.iter().enumerate() {
            g.validate(&format!("groups[{k}]"))?;
            total = total.saturating_add(g.scenes);
            if total > MAX_SCENES {
                return Err(format!(
                    "groups[{k}].scenes: the suite would hold more than {MAX_SCENES} scenes"
                ));
            }
        }
        suite.sha256 = crate::files::sha256_hex(text.as_bytes());
        Ok(suite)
    }

    /// Number of scenes in the suite.
    pub fn len(&self) -> usize {
        self.groups.iter().map(|g| g.scenes).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The group scene `index` belongs to, and its index within the group.
    pub fn group_of(&self, index: usize) -> Option<(&Group, usize)> {
        let mut start = 0;
        for g in &self.groups {
            if index < start + g.scenes {
                return Some((g, index - start));
            }
            start += g.scenes;
        }
        None
    }

    /// The seed of scene `index`: SplitMix64 of the suite seed and the index.
    pub fn scene_seed(&self, index: usize) -> u64 {
        splitmix64(self.seed ^ splitmix64(index as u64))
    }
}
