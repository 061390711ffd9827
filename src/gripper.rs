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
        Self::from_toml(&text).map_err(|m| Error::input(path, m))
    }

    /// A model from TOML text, checked as [`GripperModel::from_file`] does.
    pub fn from_toml(text: &str) -> Result<GripperModel, String> {
        let model: GripperModel = toml::from_str(text).map_err(|e| one_line(&e.to_string()))?;
        model.validate()?;
        Ok(model)
    }

    /// The Franka hand of `gripper_models/franka_hand.toml`, built in.
    pub fn franka_hand() -> GripperModel {
        toml::from_str(include_str!("../gripper_models/franka_hand.toml"))
            .expect("the shipped model parses")
    }

    /// The Robotiq 2F-85 of `gripper_models/robotiq_2f85.toml`, built in.
    pub fn robotiq_2f85() -> GripperModel {
        toml::from_str(include_str!("../gripper_models/robotiq_2f85.toml"))
            .expect("the shipped model parses")
    }

    /// A shipped preset by name.
    pub fn preset(name: &str) -> Option<GripperModel> {
        match name {
            "franka_hand" => Some(Self::franka_hand()),
            "robotiq_2f85" => Some(Self::robotiq_2f85()),
            _ => None,
        }
    }

    /// The gripper as MJCF pieces (see [`GripperMjcf`]), parked at `park`
    /// pointing straight down.
    ///
    /// Hand frame: z is the approach (palm to fingertips), x the closing axis,
    /// y along the fingers' width (f). The fingers reach from z = 0 to z = l;
    /// the palm sits on the other side of z = 0. The base is driven kinematically by a mocap
    /// body and a weld: motion is exact and smooth, yet contact forces still
    /// act on the hand through the weld's soft constraint, with no joint gains
    /// to tune. Each finger slides along x on a joint whose coordinate is the
    /// half-opening, driven by a position actuator limited to `finger_force`:
    /// commanding 0 squeezes with at most that force. The pads' contacts are
    /// stiff (solref 4 ms, solimp 0.99) and win MuJoCo's parameter mix
    /// (solmix), so a full squeeze compresses an object by about a millimetre.
    pub fn to_mjcf(&self, park: [f64; 3]) -> GripperMjcf {
        let (l, t, w, d) = (
            self.finger_length,
            self.finger_thickness,
            self.finger_width,
            self.max_opening,
        );
        let (pw, pd, ph) = (
            self.palm_width / 2.0,
            self.palm_depth / 2.0,
            self.palm_height / 2.0,
        );
        let (mu, group, half) = (self.friction, GRIPPER_GEOM_GROUP, d / 2.0);
        let finger = |side: &str, sign: f64| {
            format!(
                r#"<body name="gripper_finger_{side}">
        <joint name="gripper_slide_{side}" type="slide" axis="{sign} 0 0" limited="true" range="0 {half}" damping="{FINGER_DAMPING}" armature="0.1"/>
        <geom name="gripper_pad_{side}" type="box" pos="{x} 0 {zc}" size="{ht} {hw} {hl}" mass="0.05" friction="{mu} 0.01 0.001" condim="4" solmix="1000" solref="0.004 1" solimp="0.99 0.999 0.0005" group="{group}" rgba=".2 .2 .2 1"/>
      </body>"#,
                x = sign * t / 2.0,
                zc = l / 2.0,
                ht = t / 2.0,
                hw = w / 2.0,
                hl = l / 2.0,
            )
        };
        let [px, py, pz] = park;
        let worldbody = format!(
            r#"<body name="gripper_mocap" mocap="true" pos="{px} {py} {pz}" quat="0 1 0 0"/>
    <body name="gripper_base" pos="{px} {py} {pz}" quat="0 1 0 0">
      <freejoint name="gripper_free"/>
      <geom name="gripper_palm" type="box" pos="0 0 {pzc}" size="{pw} {pd} {ph}" mass="0.7" group="{group}" rgba=".8 .8 .8 1"/>
      {plus}
      {minus}
    </body>"#,
            pzc = -ph,
            plus = finger("plus", 1.0),
            minus = finger("minus", -1.0),
        );
        let force = self.finger_force;
        let kp = force / FULL_FORCE_LAG;
        let actuator = ["plus", "minus"]
            .map(|side| {
                format!(
                    r#"<position name="gripper_{side}" joint="gripper_slide_{side}" kp="{kp}" ctrllimited="true" ctrlrange="0 {half}" forcelimited="true" forcerange="-{force} {force}"/>"#
                )
            })
            .join("\n    ");
        let equality =
            r#"<weld body1="gripper_mocap" body2="gripper_base" solref="0.005 1"/>"#.to_string();
        GripperMjcf {
            worldbody,
            actuator,
            equality,
        }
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

/// The geom group of every gripper geom: renders hide it from the camera.
pub const GRIPPER_GEOM_GROUP: usize = 3;

/// The gripper's bodies that carry geoms, as `GripperModel::to_mjcf` names them.
pub const GRIPPER_BODIES: [&str; 3] = [
    "gripper_base",
    "gripper_finger_plus",
    "gripper_finger_minus",
];

/// Viscous damping of each finger's slide joint (N s/m): with both fingers
/// pressing at the force limit, nothing else resists the object and the
/// fingers sliding together along the closing axis.
pub const FINGER_DAMPING: f64 = 20.0;

/// How far a finger's commanded position must be inside the finger for its
/// position actuator to press with the full `finger_force` (m): the
/// actuator's gain is the force over this.
pub const FULL_FORCE_LAG: f64 = 0.002;

/// MJCF fragments of a gripper, to be placed in a model's `<worldbody>`,
/// `<actuator>` and `<equality>` sections. Bodies: `gripper_mocap` (drive it),
/// `gripper_base`, `gripper_finger_plus|minus`; actuators `gripper_plus|minus`
/// (control = half-opening, m); geoms `gripper_palm`, `gripper_pad_plus|minus`.
#[derive(Clone, Debug, PartialEq)]
pub struct GripperMjcf {
    pub worldbody: String,
    pub actuator: String,
    pub equality: String,
}

/// TOML errors span lines; the CLI prints one.
pub(crate) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_presets_are_valid() {
        let hand = GripperModel::franka_hand();
        assert_eq!((hand.max_opening, hand.finger_length), (0.08, 0.05));
        hand.validate().unwrap();
        let robotiq = GripperModel::preset("robotiq_2f85").unwrap();
        assert_eq!(robotiq.max_opening, 0.085);
        robotiq.validate().unwrap();
        assert!(GripperModel::preset("barrett").is_none());
    }
}
