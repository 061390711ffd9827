//! The physics trial of one grasp (README, "Grasp trials"): from the settled
//! state, the open gripper at a pre-grasp 5 cm back along the approach (a
//! collision there fails the trial), an approach at 0.1 m/s that stops on
//! contact, a close with the hand's force limit, a 10 cm lift and a hold.
//! Success: an object rose at least 5 cm and touches both fingers with
//! opposing contact normals. Same model, state and grasp: same outcome.

use super::mujoco::{Data, Model, ObjectKind};
use crate::error::{Error, Result};
use crate::gripper::{FULL_FORCE_LAG, GripperModel};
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
    /// How far the fingers open for the approach (m), at most the hand's d.
    pub opening: f64,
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

/// The trials' time step by default (s): the scenes' own (`scene::mjcf`).
pub const DEFAULT_TIMESTEP: f64 = 0.002;
/// The longest time step `eval --timestep` takes (s), five times the
/// default: past 2.5 ms MuJoCo softens the scenes' 5 ms contacts to twice
/// the step, and at 4 ms grasps already slip 6 points more often.
pub const MAX_TIMESTEP: f64 = 0.01;

/// A scene's model (its MJCF) as the trials step it: `config.timestep` apart.
pub fn trial_model(mjcf: &str, config: &TrialConfig) -> Result<Model> {
    let mut model = Model::from_xml_str(mjcf)?;
    model.set_timestep(config.timestep)?;
    Ok(model)
}

/// Two checks this far apart (s) find the grasp at rest, to end a close early.
pub const REST_CHECK_S: f64 = 0.02;
/// Angular speeds count as the speed of a point this far from the axis (m).
pub const ANGULAR_LEVER: f64 = 0.05;

/// Trial protocol parameters (metres, seconds).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrialConfig {
    /// MuJoCo's time step during the trials (s); the scenes settle at
    /// their own 2 ms whatever it is. Outcomes move with it: over the
    /// nightly suite, 2 ms trials succeed within a point of 0.5 ms ones,
    /// 4 ms trials six points less often (README, "Benchmarks"); `eval
    /// --timestep` and `compare` measure it on a suite. (default: 0.002)
    pub timestep: f64,
    /// Pre-grasp stand-off back along the approach. (default: 0.05)
    pub pregrasp_offset: f64,
    /// Approach and lift speed (m/s). (default: 0.1)
    pub speed: f64,
    /// Stopping this much short of the grasp on contact is an approach collision. (default: 0.01)
    pub approach_tolerance: f64,
    /// Time given to the fingers to close. (default: 0.6)
    pub close_s: f64,
    /// Speed at which each finger's commanded position moves in while
    /// closing (m/s), as a real gripper's grasp speed limits it (a Franka
    /// hand's or a Robotiq 2F-85's, 0.02-0.15 m/s). (default: 0.1)
    pub closing_speed: f64,
    /// The close (in either engine) ends before `close_s` once both
    /// fingers press with their full force and the world's fastest speed
    /// (of a body, or of a point `ANGULAR_LEVER` from its axis) has stayed
    /// below this at two checks 20 ms apart (m/s): what would follow is at
    /// rest. 0 runs every close to `close_s`. (default: 0.001, settling's
    /// rest speed)
    pub close_rest_speed: f64,
    /// Lift height. (default: 0.10)
    pub lift: f64,
    /// Hold after the lift. (default: 0.5)
    pub hold_s: f64,
    /// The hold (in either engine) ends before `hold_s` once the world's
    /// fastest speed (as `close_rest_speed` measures it) has stayed below
    /// this at two checks 20 ms apart (m/s): the hand is still, so what
    /// would follow is at rest, and the judgement the same. 0 runs every
    /// hold to `hold_s`. (default: 0.001, settling's rest speed)
    pub hold_rest_speed: f64,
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
            timestep: DEFAULT_TIMESTEP,
            pregrasp_offset: 0.05,
            speed: 0.1,
            approach_tolerance: 0.01,
            close_s: 0.6,
            closing_speed: 0.1,
            close_rest_speed: 1e-3,
            lift: 0.10,
            hold_s: 0.5,
            hold_rest_speed: 1e-3,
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
    slide_dofs: [usize; 2],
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
        let slides = [
            need(ObjectKind::Joint, "gripper_slide_plus")?,
            need(ObjectKind::Joint, "gripper_slide_minus")?,
        ];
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
            slides: slides.map(|j| model.joint_qpos_address(j)),
            slide_dofs: slides.map(|j| model.joint_dof_address(j)),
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

    /// The fastest speed in the world (m/s): of each free body (the
    /// objects' and the hand's), its linear speed or its angular speed times
    /// `ANGULAR_LEVER`, as settling measures it; of each finger, its sliding
    /// speed. Every dof that is no finger's belongs to a free body, six each
    /// (the scene's MJCF gives objects no other joints); were that not so,
    /// the largest component counts.
    fn world_speed(&self, qvel: &[f64]) -> f64 {
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let free: Vec<f64> = qvel
            .iter()
            .enumerate()
            .filter(|(d, _)| !self.slide_dofs.contains(d))
            .map(|(_, v)| *v)
            .collect();
        if !free.len().is_multiple_of(6) {
            return qvel.iter().fold(0.0, |m, v| m.max(v.abs()));
        }
        let bodies = free
            .chunks_exact(6)
            .map(|v| norm(&v[..3]).max(norm(&v[3..]) * ANGULAR_LEVER));
        let fingers = self.slide_dofs.iter().map(|&d| qvel[d].abs());
        bodies.chain(fingers).fold(0.0, f64::max)
    }

    /// Whether each finger's commanded position is shut, or far enough
    /// inside the finger for its actuator to press with its full force
    /// (`FULL_FORCE_LAG`), so that moving it further in changes nothing.
    fn squeezing_at_full_force(&self, data: &Data<'_>) -> bool {
        self.actuators
            .iter()
            .zip(self.slides)
            .all(|(&a, q)| data.ctrl()[a] <= (data.qpos()[q] - FULL_FORCE_LAG).max(0.0))
    }

    fn touching(&self, data: &Data<'_>) -> bool {
        data.contacts()
            .any(|c| self.geoms.contains(&c.geom1) != self.geoms.contains(&c.geom2))
    }
}

/// A body's pose at one instant: (body name, position (m), quaternion w x y z).
pub type BodyPose = (String, [f64; 3], [f64; 4]);

/// Poses along a trial, sampled at a fixed interval: for `edgegrasp replay`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// (time since the trial began (s), [(body name, position, quaternion w x y z)]).
    /// The hand's bodies are `gripper_base`, `gripper_finger_plus` and `gripper_finger_minus`.
    pub samples: Vec<(f64, Vec<BodyPose>)>,
}

/// A trajectory in the making: the interval and the last sample's time.
pub(crate) struct Recorder {
    pub every_s: f64,
    pub next_s: f64,
    pub trajectory: Trajectory,
}

impl Recorder {
    pub(crate) fn new(every_s: f64) -> Recorder {
        Recorder {
            every_s,
            next_s: 0.0,
            trajectory: Trajectory::default(),
        }
    }

    /// Takes a sample when one is due at time `t`.
    pub(crate) fn offer(
        &mut self,
        t: f64,
        poses: impl FnOnce() -> Vec<(String, [f64; 3], [f64; 4])>,
    ) {
        if t + 1e-9 >= self.next_s {
            self.trajectory.samples.push((t, poses()));
            self.next_s = t + self.every_s;
        }
    }
}

/// One trial in progress: the hand, the target, and the bodies whose rise is measured.
struct Trial<'c> {
    hand: Hand,
    target_body: usize,
    /// Every object body (and the target), with its height before the trial.
    bodies: Vec<(usize, f64)>,
    t0: f64,
    dt: f64,
    config: &'c TrialConfig,
    recorder: Option<std::cell::RefCell<Recorder>>,
}

/// Whether a phase's world has come to rest: still at two checks in a row,
/// `REST_CHECK_S` apart (both engines' closes and holds end on it).
pub(crate) struct RestWatch {
    every: usize,
    calm: usize,
}

impl RestWatch {
    pub(crate) fn new(dt: f64) -> RestWatch {
        RestWatch {
            every: (REST_CHECK_S / dt).round().max(1.0) as usize,
            calm: 0,
        }
    }

    /// After step `k` of the phase: checks `still` when a check is due.
    pub(crate) fn at_rest(&mut self, k: usize, still: impl FnOnce() -> bool) -> bool {
        if k.is_multiple_of(self.every) {
            self.calm = if still() { self.calm + 1 } else { 0 };
        }
        self.calm >= 2
    }
}

/// A phase either hands over to the next or ends the trial with an outcome.
type Phase<T> = std::result::Result<T, Outcome>;

impl Trial<'_> {
    fn step(&self, data: &mut Data<'_>) -> Phase<()> {
        data.step().map_err(|_| Outcome::Unstable)?;
        if let Some(r) = &self.recorder {
            let model = data.model();
            let named = crate::gripper::GRIPPER_BODIES
                .iter()
                .filter_map(|n| model.id(ObjectKind::Body, n));
            let bodies: Vec<usize> = self.bodies.iter().map(|b| b.0).chain(named).collect();
            r.borrow_mut().offer(data.time() - self.t0, || {
                bodies
                    .iter()
                    .map(|&b| {
                        (
                            model.name(ObjectKind::Body, b).unwrap_or_default(),
                            data.body_pos(b),
                            data.body_quat(b),
                        )
                    })
                    .collect()
            });
        }
        Ok(())
    }

    /// The open hand teleported to the pre-grasp pose must touch nothing.
    fn pregrasp(
        &self,
        data: &mut Data<'_>,
        start: Vector3<f64>,
        rot: &UnitQuaternion<f64>,
        open: f64,
    ) -> Phase<()> {
        self.hand.teleport(data, start, rot, open);
        if self.hand.touching(data) {
            return Err(Outcome::PregraspCollision);
        }
        Ok(())
    }

    /// Moves along the approach at the trial speed, stopping on first contact;
    /// stopping more than the tolerance short fails. Returns where it stopped.
    fn approach(
        &self,
        data: &mut Data<'_>,
        start: Vector3<f64>,
        approach: Vector3<f64>,
    ) -> Phase<Vector3<f64>> {
        let travel = self.config.pregrasp_offset;
        let mut done = 0.0;
        while done < travel {
            done = (done + self.config.speed * self.dt).min(travel);
            data.set_mocap_pos(self.hand.mocap, (start + approach * done).into());
            self.step(data)?;
            if self.hand.touching(data) {
                break;
            }
        }
        if travel - done > self.config.approach_tolerance {
            return Err(Outcome::ApproachCollision);
        }
        Ok(start + approach * done)
    }

    /// The pads' contact normals (from the pad towards the body) with `body`.
    fn pad_touches(&self, data: &Data<'_>, body: usize) -> [Option<Vector3<f64>>; 2] {
        let model = data.model();
        self.hand.pads.map(|pad| {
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
                    if c.geom1 == pad { n } else { -n }
                })
            })
        })
    }

    /// Closes with the force limit, each finger's commanded position moving
    /// in at the closing speed (commanded at once, the fingers slammed in at
    /// metres a second and drove a small object centimetres into the table);
    /// returns whether a pad touched the target.
    fn close(&self, data: &mut Data<'_>) -> Phase<bool> {
        let open = self.hand.actuators.map(|a| data.ctrl()[a]);
        let mut touched_target = false;
        let mut rest = RestWatch::new(self.dt);
        for k in 1..=(self.config.close_s / self.dt).round() as usize {
            let travel = self.config.closing_speed * self.dt * k as f64;
            for (&a, open) in self.hand.actuators.iter().zip(open) {
                data.ctrl_mut()[a] = (open - travel).max(0.0);
            }
            self.step(data)?;
            // The table (world body) is no object to slip from.
            touched_target |= self.target_body != 0
                && self
                    .pad_touches(data, self.target_body)
                    .iter()
                    .any(Option::is_some);
            if rest.at_rest(k, || {
                self.hand.squeezing_at_full_force(data)
                    && self.hand.world_speed(data.qvel()) < self.config.close_rest_speed
            }) {
                // Commanded shut: the same full force, and the same
                // squeeze as the close run to its end would leave.
                for &a in &self.hand.actuators {
                    data.ctrl_mut()[a] = 0.0;
                }
                break;
            }
        }
        Ok(touched_target)
    }

    /// Lifts straight up at the trial speed, then holds until `hold_s` or rest.
    fn lift_and_hold(&self, data: &mut Data<'_>, here: Vector3<f64>) -> Phase<()> {
        let c = self.config;
        let lift_steps = (c.lift / c.speed / self.dt).round() as usize;
        for k in 1..=lift_steps {
            let up = Vector3::z() * (c.lift * k as f64 / lift_steps as f64);
            data.set_mocap_pos(self.hand.mocap, (here + up).into());
            self.step(data)?;
        }
        let mut rest = RestWatch::new(self.dt);
        for k in 1..=(c.hold_s / self.dt).round() as usize {
            self.step(data)?;
            if rest.at_rest(k, || self.hand.world_speed(data.qvel()) < c.hold_rest_speed) {
                break;
            }
        }
        Ok(())
    }

    fn rise(&self, data: &Data<'_>, body: usize) -> f64 {
        let before = self
            .bodies
            .iter()
            .find(|(b, _)| *b == body)
            .map_or(self.bodies[0].1, |(_, z)| *z);
        data.body_pos(body)[2] - before
    }

    fn lifted(&self, data: &Data<'_>) -> Vec<String> {
        self.bodies
            .iter()
            .filter(|(b, _)| self.rise(data, *b) >= self.config.success_rise)
            .filter_map(|(b, _)| data.model().name(ObjectKind::Body, *b))
            .collect()
    }

    /// After the hold: success when the target came up held between both
    /// pads (normals opposed); else what came up, or whether it was touched.
    fn judge(&self, data: &Data<'_>, touched_target: bool) -> Outcome {
        let lifted = self.lifted(data);
        let target = data
            .model()
            .name(ObjectKind::Body, self.target_body)
            .unwrap_or_default();
        let held = match self.pad_touches(data, self.target_body) {
            [Some(a), Some(b)] => a.dot(&b) < -0.5,
            _ => false,
        };
        if lifted.contains(&target) && held {
            Outcome::Success
        } else if !lifted.is_empty() && !lifted.contains(&target) {
            Outcome::WrongObject
        } else if touched_target {
            Outcome::Slipped
        } else {
            Outcome::NoContact
        }
    }
}

/// Runs one trial on `data` (left in the trial's final state) against
/// `target`, a body name: pre-grasp, approach, close, lift and hold, each
/// phase able to end it with its own outcome, then the judgement.
pub fn run_trial(
    data: &mut Data<'_>,
    hand_model: &GripperModel,
    grasp: &Grasp,
    target: &str,
    config: &TrialConfig,
) -> Result<TrialResult> {
    run_trial_recorded(data, hand_model, grasp, target, config, None).map(|(r, _)| r)
}

/// [`run_trial`], sampling every body's pose every `record_every_s` seconds when given.
pub fn run_trial_recorded(
    data: &mut Data<'_>,
    hand_model: &GripperModel,
    grasp: &Grasp,
    target: &str,
    config: &TrialConfig,
    record_every_s: Option<f64>,
) -> Result<(TrialResult, Trajectory)> {
    let model = data.model();
    if model.timestep() != config.timestep {
        return Err(Error::Usage(format!(
            "the model steps {} s apart, the trial asks for {} s: compile it with trial_model",
            model.timestep(),
            config.timestep
        )));
    }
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
    let bodies = (1..model.nbody())
        .filter(|&b| {
            model
                .name(ObjectKind::Body, b)
                .is_some_and(|n| n.starts_with("obj_") || n == target)
        })
        .map(|b| (b, data.body_pos(b)[2]))
        .collect();
    let trial = Trial {
        hand,
        target_body,
        bodies,
        t0: data.time(),
        dt: model.timestep(),
        config,
        recorder: record_every_s.map(|e| std::cell::RefCell::new(Recorder::new(e))),
    };
    let mut phases = || -> Phase<Outcome> {
        let opening = grasp.opening.clamp(0.0, hand_model.max_opening);
        trial.pregrasp(data, start, &rot, opening / 2.0)?;
        let here = trial.approach(data, start, approach)?;
        let touched_target = trial.close(data)?;
        trial.lift_and_hold(data, here)?;
        Ok(trial.judge(data, touched_target))
    };
    let outcome = phases().unwrap_or_else(|early| early);
    let result = TrialResult {
        outcome,
        lifted: trial.lifted(data),
        target_rise: trial.rise(data, target_body),
        simulated_s: data.time() - trial.t0,
    };
    let trajectory = trial
        .recorder
        .map(|r| r.into_inner().trajectory)
        .unwrap_or_default();
    Ok((result, trajectory))
}
