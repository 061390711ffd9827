//! Parallel-jaw gripper models (`gripper_models/*.toml`): the hand geometry
//! theta = (l, t, w, d) of the paper, the palm, and the grasp force.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A two-finger parallel gripper.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperModel {
    pub name: String,
    /// l: finger length, how far the fingers reach past the palm (m).
    pub finger_length: f64,
    /// t: finger thickness along the closing axis (m).
    pub finger_thickness: f64,
    /// w: finger width along f, across the closing axis (m).
    pub finger_width: f64,
    /// d: maximum opening between the fingers (m).
    pub max_opening: f64,
    /// Palm extent along the closing axis (m).
    pub palm_width: f64,
    /// Palm extent along f (m).
    pub palm_depth: f64,
    /// Palm extent along the approach (m).
    pub palm_height: f64,
    /// Grasp force limit per finger (N).
    pub finger_force: f64,
    /// Sliding friction coefficient of the finger pads.
    pub friction: f64,
}

impl GripperModel {
    /// Reads and validates a gripper TOML file.
    pub fn from_file(path: &Path) -> Result<GripperModel> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::input(path, format!("cannot read: {e}")))?;
        let model: GripperModel =
            toml::from_str(&text).map_err(|e| Error::input(path, one_line(&e.to_string())))?;
        model.validate().map_err(|m| Error::input(path, m))?;
        Ok(model)
    }

    /// The Franka hand of `gripper_models/franka_hand.toml`, built in.
    pub fn franka_hand() -> GripperModel {
        toml::from_str(include_str!("../gripper_models/franka_hand.toml"))
            .expect("the shipped model parses")
    }

    fn validate(&self) -> Result<(), String> {
        let fields = [
            ("finger_length", self.finger_length),
            ("finger_thickness", self.finger_thickness),
            ("finger_width", self.finger_width),
            ("max_opening", self.max_opening),
            ("palm_width", self.palm_width),
            ("palm_depth", self.palm_depth),
            ("palm_height", self.palm_height),
            ("finger_force", self.finger_force),
            ("friction", self.friction),
        ];
        for (name, value) in fields {
            if !(value.is_finite() && value > 0.0) {
                return Err(format!("{name} must be a positive number, got {value}"));
            }
        }
        if self.palm_width < self.max_opening + 2.0 * self.finger_thickness {
            return Err("palm_width must hold both fingers at full opening (>= max_opening + 2 finger_thickness)".into());
        }
        Ok(())
    }
}

/// TOML errors span lines; the CLI prints one.
pub(crate) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_franka_hand_is_valid() {
        let hand = GripperModel::franka_hand();
        assert_eq!((hand.max_opening, hand.finger_length), (0.08, 0.05));
        hand.validate().unwrap();
    }
}
