//! The physics trial of one grasp (README, "Grasp trials"): from the settled
//! state, the open gripper at a pre-grasp 5 cm back along the approach (a
//! collision there fails the trial), an approach at 0.1 m/s that stops on
//! contact, a close with the hand's force limit, a 10 cm lift and a hold.
//! Success: an object rose at least 5 cm and touches both fingers with
//! opposing contact normals. Same model, state and grasp: same outcome.

use super::mujoco::{Data, Model, ObjectKind};
use crate::error::{Error, Result};
use crate::gripper::GripperModel;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A grasp in the world frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grasp {
    /// Where the fingertips' midpoint goes (m).
    pub tip: [f64; 3],
    /// The approach direction: palm to fingertips (unit).
    pub approach: [f64; 3],
    /// The closing axis (unit, made perpendicular to the approach).
    pub closing: [f64; 3],
}

/// How a trial ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Success,
    /// The open hand at the pre-grasp pose already touches something.
    PregraspCollision,
    /// The hand met something more than `approach_tolerance` short of the grasp.
    ApproachCollision,
    /// The fingers closed on nothing.
    NoContact,
    /// The fingers touched the object but it did not come up.
    Slipped,
    /// Something came up, but not the object the grasp was aimed at.
    WrongObject,
    /// MuJoCo warned (divergence, full buffers): the trial cannot be trusted.
    Unstable,
}

impl Outcome {
    /// The name as `candidates.csv` and `summary.json` write it.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::PregraspCollision => "pregrasp_collision",
            Outcome::ApproachCollision => "approach_collision",
            Outcome::NoContact => "no_contact",
            Outcome::Slipped => "slipped",
            Outcome::WrongObject => "wrong_object",
            Outcome::Unstable => "unstable",
        }
    }
}

/// Trial protocol parameters (metres, seconds).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrialConfig {
    /// Pre-grasp stand-off back along the approach. (default: 0.05)
    pub pregrasp_offset: f64,
    /// Approach and lift speed (m/s). (default: 0.1)
    pub speed: f64,
    /// Stopping this much short of the grasp on contact is an approach collision. (default: 0.01)
    pub approach_tolerance: f64,
    /// Time given to the fingers to close. (default: 0.6)
    pub close_s: f64,
    /// Lift height. (default: 0.10)
    pub lift: f64,
    /// Hold after the lift. (default: 0.5)
    pub hold_s: f64,
    /// An object counts as lifted when it rose this much. (default: 0.05)
    pub success_rise: f64,
}

impl Grasp {
    /// The hand's pose for this grasp: origin at the finger roots, `finger_length`
    /// behind the fingertips; z the approach, x the closing axis (made
    /// perpendicular to it). None when the axes are degenerate.
    pub fn hand_pose(&self, finger_length: f64) -> Option<Isometry3<f64>> {
        let z = Vector3::from(self.approach).try_normalize(1e-9)?;
        let a = Vector3::from(self.closing);
        let x = (a - z * a.dot(&z)).try_normalize(1e-9)?;
        let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            Matrix3::from_columns(&[x, z.cross(&x), z]),
        ));
        let origin = Vector3::from(self.tip) - z * finger_length;
        Some(Isometry3::from_parts(Translation3::from(origin), rotation))
    }
}

impl Default for TrialConfig {
    fn default() -> Self {
        TrialConfig {
            pregrasp_offset: 0.05,
            speed: 0.1,
            approach_tolerance: 0.01,
            close_s: 0.6,
            lift: 0.10,
            hold_s: 0.5,
            success_rise: 0.05,
        }
    }
}

/// What a trial measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialResult {
    pub outcome: Outcome,
    /// Bodies that rose at least `success_rise`.
    pub lifted: Vec<String>,
    /// How far the target rose (m).
    pub target_rise: f64,
    /// Simulated time (s).
    pub simulated_s: f64,
}

/// The gripper's handles in a model made by `GripperModel::to_mjcf`.
struct Hand {
    mocap: usize,
    free_qpos: usize,
    free_qvel: usize,
    slides: [usize; 2],
    actuators: [usize; 2],
    pads: [usize; 2],
    geoms: Vec<usize>,
}

impl Hand {
    fn find(model: &Model) -> Result<Hand> {
        let need = |kind, name: &str| {
            model
                .id(kind, name)
                .ok_or_else(|| Error::Usage(format!("the model has no gripper ({name} missing)")))
        };
        let free = need(ObjectKind::Joint, "gripper_free")?;
        let mocap_body = need(ObjectKind::Body, "gripper_mocap")?;
        let geoms = (0..model.ngeom())
            .filter(|&g| {
                model
                    .name(ObjectKind::Geom, g)
                    .is_some_and(|n| n.starts_with("gripper_"))
            })
            .collect();
        Ok(Hand {
            mocap: model
                .body_mocap(mocap_body)
                .expect("gripper_mocap is a mocap body"),
            free_qpos: model.joint_qpos_address(free),
            free_qvel: model.joint_dof_address(free),
            slides: [
                model.joint_qpos_address(need(ObjectKind::Joint, "gripper_slide_plus")?),
                model.joint_qpos_address(need(ObjectKind::Joint, "gripper_slide_minus")?),
            ],
            actuators: [
                need(ObjectKind::Actuator, "gripper_plus")?,
                need(ObjectKind::Actuator, "gripper_minus")?,
            ],
            pads: [
                need(ObjectKind::Geom, "gripper_pad_plus")?,
                need(ObjectKind::Geom, "gripper_pad_minus")?,
            ],
            geoms,
        })
    }

    /// Puts the hand (and its mocap) at a pose with the fingers at `half_opening`, at rest.
    fn teleport(
        &self,
        data: &mut Data<'_>,
        pos: Vector3<f64>,
        rot: &UnitQuaternion<f64>,
        half_opening: f64,
    ) {
        let q = [rot.w, rot.i, rot.j, rot.k];
        let qpos = data.qpos_mut();
        qpos[self.free_qpos..self.free_qpos + 3].copy_from_slice(pos.as_slice());
        qpos[self.free_qpos + 3..self.free_qpos + 7].copy_from_slice(&q);
        for &s in &self.slides {
            qpos[s] = half_opening;
        }
        data.qvel_mut()[self.free_qvel..self.free_qvel + 6].fill(0.0);
        data.set_mocap_pos(self.mocap, pos.into());
        data.set_mocap_quat(self.mocap, q);
        for &a in &self.actuators {
            data.ctrl_mut()[a] = half_opening;
        }
        data.forward();
    }

    fn touching(&self, data: &Data<'_>) -> bool {
        data.contacts()
            .any(|c| self.geoms.contains(&c.geom1) != self.geoms.contains(&c.geom2))
    }
}

/// Runs one trial on `data` (left in the trial's final state) against `target`, a body name.
pub fn run_trial(
    data: &mut Data<'_>,
    hand_model: &GripperModel,
    grasp: &Grasp,
    target: &str,
    config: &TrialConfig,
) -> Result<TrialResult> {
    let model = data.model();
    let hand = Hand::find(model)?;
    let target_body = model
        .id(ObjectKind::Body, target)
        .ok_or_else(|| Error::Usage(format!("no body named '{target}'")))?;
    let pose = grasp.hand_pose(hand_model.finger_length).ok_or_else(|| {
        Error::Usage("degenerate grasp: zero approach, or closing axis along it".into())
    })?;
    let (rot, goal) = (pose.rotation, pose.translation.vector);
    let approach = rot * Vector3::z();
    let start = goal - approach * config.pregrasp_offset;
    let open = hand_model.max_opening / 2.0;
    let t0 = data.time();
    let bodies: Vec<usize> = (1..model.nbody())
        .filter(|&b| {
            model
                .name(ObjectKind::Body, b)
                .is_some_and(|n| n.starts_with("obj_") || n == target)
        })
        .collect();
    let heights: Vec<f64> = bodies.iter().map(|&b| data.body_pos(b)[2]).collect();
    let result = |data: &Data<'_>, outcome| {
        let rise = |b: usize| {
            data.body_pos(b)[2] - heights[bodies.iter().position(|&x| x == b).unwrap_or(0)]
        };
        TrialResult {
            outcome,
            lifted: bodies
                .iter()
                .filter(|&&b| rise(b) >= config.success_rise)
                .filter_map(|&b| model.name(ObjectKind::Body, b))
                .collect(),
            target_rise: rise(target_body),
            simulated_s: data.time() - t0,
        }
    };
    hand.teleport(data, start, &rot, open);
    if hand.touching(data) {
        return Ok(result(data, Outcome::PregraspCollision));
    }
    let step = |data: &mut Data<'_>| data.step().is_ok();
    // Approach, stopping on contact.
    let dt = model.timestep();
    let travel = config.pregrasp_offset;
    let mut done = 0.0;
    while done < travel {
        done = (done + config.speed * dt).min(travel);
        data.set_mocap_pos(hand.mocap, (start + approach * done).into());
        if !step(data) {
            return Ok(result(data, Outcome::Unstable));
        }
        if hand.touching(data) {
            break;
        }
    }
    if travel - done > config.approach_tolerance {
        return Ok(result(data, Outcome::ApproachCollision));
    }
    // Close with the force limit.
    for &a in &hand.actuators {
        data.ctrl_mut()[a] = 0.0;
    }
    let mut touched_target = false;
    let pad_touches = |data: &Data<'_>, body: usize| -> [Option<Vector3<f64>>; 2] {
        hand.pads.map(|pad| {
            data.contacts().find_map(|c| {
                let other = if c.geom1 == pad {
                    c.geom2
                } else if c.geom2 == pad {
                    c.geom1
                } else {
                    return None;
                };
                (model.geom_body(other) == body).then(|| {
                    let n = Vector3::from(c.normal);
                    if c.geom1 == pad { n } else { -n } // from the pad towards the object
                })
            })
        })
    };
    let steps = (config.close_s / dt).round() as usize;
    for _ in 0..steps {
        if !step(data) {
            return Ok(result(data, Outcome::Unstable));
        }
        // The table (world body) is no object to slip from.
        touched_target |=
            target_body != 0 && pad_touches(data, target_body).iter().any(Option::is_some);
    }
    // Lift and hold.
    let here = start + approach * done;
    let lift_steps = (config.lift / config.speed / dt).round() as usize;
    for k in 1..=lift_steps {
        let up = Vector3::z() * (config.lift * k as f64 / lift_steps as f64);
        data.set_mocap_pos(hand.mocap, (here + up).into());
        if !step(data) {
            return Ok(result(data, Outcome::Unstable));
        }
    }
    for _ in 0..(config.hold_s / dt).round() as usize {
        if !step(data) {
            return Ok(result(data, Outcome::Unstable));
        }
    }
    let res = result(data, Outcome::Success);
    let target_name = model
        .name(ObjectKind::Body, target_body)
        .unwrap_or_default();
    let held = match pad_touches(data, target_body) {
        [Some(a), Some(b)] => a.dot(&b) < -0.5,
        _ => false,
    };
    let outcome = if res.lifted.contains(&target_name) && held {
        Outcome::Success
    } else if !res.lifted.is_empty() && !res.lifted.contains(&target_name) {
        Outcome::WrongObject
    } else if touched_target {
        Outcome::Slipped
    } else {
        Outcome::NoContact
    };
    Ok(TrialResult { outcome, ..res })
}
