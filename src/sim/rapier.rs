//! The grasp trial in a second, independent engine: rapier3d. The same world
//! (the settled poses, the same primitive shapes, masses and friction that
//! MuJoCo gets) and the same hand, protocol and outcome rules as
//! [`super::trial`], so that a success rate can be checked against a second
//! contact model.
//!
//! The hand: its base (the palm) is a kinematic body moved along the
//! trial's pre-grasp, approach, lift and hold trajectory; each finger is a
//! dynamic body on a prismatic joint to the base, held open by a stiff
//! position motor; to close, each finger moves in at the trial's closing
//! speed (`TrialConfig::closing_speed`) until its pad touches, then
//! presses with the model's finger force, as a real gripper's grasp does
//! and as MuJoCo's force-limited position actuator does once its commanded
//! position, moving in at the same speed, has passed the pad. (A velocity
//! motor does not serve: rapier's motor impulse is what reaches the target
//! speed, not the force limit, so a blocked finger pressed with a tenth of
//! it; and linear damping on the jointed fingers, tried to cap their
//! speed, had no effect.) The hand's colliders do not collide with one
//! another.
//!
//! Settings, each chosen for a reason:
//! - `DT` 2 ms, MuJoCo's timestep; `SOLVER_ITERATIONS` 8 (rapier's default
//!   is 4; the squeeze between two stiff pad contacts gets twice that).
//! - Contacts stiffer than rapier's default (`CONTACT_HZ`,
//!   `ALLOWED_PENETRATION`), near MuJoCo's pad contacts; the same for
//!   contacts with the table and walls, as MuJoCo's are (rapier's own
//!   default for contacts with a fixed body, 60 Hz at damping ratio 10, left
//!   the table's contacts four times softer and the median settled scene
//!   drifting 0.54 mm instead of 0.14 in `clutter_pile`).
//! - Friction combines by the maximum of the two colliders' coefficients,
//!   as MuJoCo combines it; restitution 0 (MuJoCo's contacts do not bounce).
//! - Rolling and torsional friction (`ROLLING_FRICTION`, MuJoCo's 0.2 mm;
//!   `TORSIONAL_FRICTION`, 1 cm), which rapier does not have, as joints
//!   between touching bodies whose force-limited angular motors the solver
//!   solves with the contacts (`update_rolling_and_torsional_friction`):
//!   without them a cylinder lying on the table rolled up to 8 mm off
//!   MuJoCo's rest in a second, and a jar standing on one point of its rim
//!   spun about it.
//! - The table top is an unbounded plane, as MuJoCo's table plane collides
//!   (a box of the table's size let an overhanging cup roll off the edge);
//!   the bin's walls have MuJoCo's default friction, as in the MJCF.
//! - CCD off: nothing in a trial moves faster than 0.1 m/s except a falling
//!   object, and the thinnest part (a 1 cm finger) is far thicker than a
//!   step's travel.
//! - A contact touches when its points are within `TOUCH` (0.1 mm):
//!   rapier also keeps predictive contacts a few millimetres apart, and its
//!   solver leaves resting contacts micrometres apart; MuJoCo's contacts
//!   with zero margin start at touch.
//! - Contact recycling off: with it, rapier 0.36 keeps a pair's contacts
//!   while the pair moves less than 5 cm between full updates, so a
//!   closing finger never met the object it closed on.
//!
//! Same world, grasp and settings: same outcome (one thread, fixed order).

use super::trial::{
    ANGULAR_LEVER, BodyPose, Grasp, Outcome, Recorder, RestWatch, Trajectory, TrialConfig,
    TrialResult,
};
use crate::error::{Error, Result};
use crate::geometry::collision::{Primitive, to_pose};
use crate::gripper::GripperModel;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d_f64::prelude::*;

/// Simulation step (s), MuJoCo's.
pub const DT: f64 = 0.002;
/// Velocity-solver iterations per step.
pub const SOLVER_ITERATIONS: usize = 8;
/// Contact points this close count as touching (m): rapier's solver leaves
/// resting contacts a few micrometres apart.
pub const TOUCH: f64 = 1e-4;
/// Contact stiffness as a spring's natural frequency (Hz) and damping
/// ratio: rapier's default (30 Hz, 10) let the pads sink 1.5 cm into a
/// squeezed box; MuJoCo's pad contacts (solref 4 ms) are near 250 Hz.
pub const CONTACT_HZ: f64 = 250.0;
pub const CONTACT_DAMPING_RATIO: f64 = 1.0;
/// Penetration left uncorrected (m); rapier's default is 5 mm.
pub const ALLOWED_PENETRATION: f64 = 0.0005;
/// Mass of each finger (kg), MuJoCo's pad.
pub const FINGER_MASS: f64 = 0.05;
/// Rolling friction (m): the lever arm of the torque, up to this times the
/// normal force, that resists an object rolling on what it touches; the
/// third friction coefficient of MuJoCo's object and table geoms (condim 6).
pub const ROLLING_FRICTION: f64 = 0.0002;
/// Torsional friction (m): the same for spinning about the contact normal;
/// the second friction coefficient of MuJoCo's object geoms.
pub const TORSIONAL_FRICTION: f64 = 0.01;

/// The velocity gain of the friction joints' motors (1/s, rapier's
/// acceleration-based motors): high, so that below its torque limit a
/// motor stops the relative rotation within the step, as static friction does.
const FRICTION_MOTOR_DAMPING: f64 = 1e4;

/// A contact pair: its two colliders' raw handles, ordered for a
/// deterministic order of the friction joints.
type PairKey = ((u32, u32), (u32, u32));

/// A dynamic body of the world.
#[derive(Clone, Debug)]
pub struct BodySpec {
    /// The body's name (`obj_k`), as MuJoCo names it.
    pub name: String,
    /// Its parts in the body frame.
    pub parts: Vec<(Isometry3<f64>, Primitive)>,
    /// Total mass (kg), spread over the parts by volume.
    pub mass: f64,
    /// Sliding friction coefficient.
    pub friction: f64,
    pub pose: Isometry3<f64>,
}

/// What rapier simulates: the table top, fixed geometry and dynamic bodies
/// (world frame, z up). The table top is the plane z = 0, unbounded, as
/// MuJoCo's table plane collides: an object overhanging the table's edge
/// (a cup's handle) rests on it in both engines.
#[derive(Clone, Debug)]
pub struct WorldSpec {
    /// Sliding friction of the table top.
    pub table_friction: f64,
    /// Fixed geometry (bin walls) and its sliding friction.
    pub fixed: Vec<(Isometry3<f64>, Primitive, f64)>,
    pub bodies: Vec<BodySpec>,
}

const HAND_GROUP: Group = Group::GROUP_1;

/// nalgebra from glam.
fn vec3(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

fn collider(part: &Isometry3<f64>, shape: &Primitive) -> ColliderBuilder {
    let (shape_parry, fix) = shape.parry();
    ColliderBuilder::new(shape_parry)
        .position(to_pose(&Isometry3::from_parts(
            part.translation,
            part.rotation * fix,
        )))
        .friction_combine_rule(CoefficientCombineRule::Max)
        .restitution(0.0)
}

/// The rapier world of a trial, with the hand's handles.
pub struct RapierWorld {
    world: PhysicsWorld,
    /// (name, body, height at the start).
    bodies: Vec<(String, RigidBodyHandle, f64)>,
    base: RigidBodyHandle,
    fingers: [RigidBodyHandle; 2],
    pads: [ColliderHandle; 2],
    joints: [ImpulseJointHandle; 2],
    hand_colliders: Vec<ColliderHandle>,
    /// The rolling and torsional friction joint of each touching pair.
    friction_joints: std::collections::BTreeMap<PairKey, ImpulseJointHandle>,
    hand: GripperModel,
    /// Whether the fingers are closing (driven each step), and how fast (m/s).
    closing: bool,
    closing_speed: f64,
    /// Simulated time since the trial began (s), and the poses sampled along it.
    time: f64,
    recorder: Option<Recorder>,
}

impl RapierWorld {
    /// The world with the hand at `pose` (its frame as [`Grasp::hand_pose`]),
    /// fingers at `half_opening`.
    pub fn new(
        spec: &WorldSpec,
        hand: &GripperModel,
        pose: &Isometry3<f64>,
        half_opening: f64,
    ) -> RapierWorld {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        world.integration_parameters.dt = DT;
        world.integration_parameters.num_solver_iterations = SOLVER_ITERATIONS;
        world.integration_parameters.contact_recycling = false;
        world.integration_parameters.contact_softness =
            SpringCoefficients::new(CONTACT_HZ, CONTACT_DAMPING_RATIO);
        world.integration_parameters.static_contact_softness =
            world.integration_parameters.contact_softness;
        world.integration_parameters.normalized_allowed_linear_error = ALLOWED_PENETRATION;
        let ground = world.insert_body(RigidBodyBuilder::fixed());
        world.insert_collider(
            ColliderBuilder::halfspace(nalgebra::Unit::new_unchecked(Vector::Z))
                .friction(spec.table_friction)
                .friction_combine_rule(CoefficientCombineRule::Max)
                .restitution(0.0),
            Some(ground),
        );
        for (pose, shape, friction) in &spec.fixed {
            world.insert_collider(collider(pose, shape).friction(*friction), Some(ground));
        }
        let mut bodies = Vec::new();
        for b in &spec.bodies {
            let handle = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(to_pose(&b.pose))
                    .can_sleep(false),
            );
            let total: f64 = b.parts.iter().map(|(_, s)| s.volume()).sum();
            for (part, shape) in &b.parts {
                world.insert_collider(
                    collider(part, shape)
                        .friction(b.friction)
                        .mass(b.mass * shape.volume() / total),
                    Some(handle),
                );
            }
            bodies.push((b.name.clone(), handle, b.pose.translation.z));
        }
        let groups = InteractionGroups::new(HAND_GROUP, !HAND_GROUP, InteractionTestMode::And);
        let base =
            world.insert_body(RigidBodyBuilder::kinematic_position_based().pose(to_pose(pose)));
        let (pw, pd, ph) = (
            hand.palm_width / 2.0,
            hand.palm_depth / 2.0,
            hand.palm_height / 2.0,
        );
        let palm = world.insert_collider(
            ColliderBuilder::cuboid(pw, pd, ph)
                .translation(Vector::new(0.0, 0.0, -ph))
                .collision_groups(groups)
                .friction(hand.friction)
                .friction_combine_rule(CoefficientCombineRule::Max),
            Some(base),
        );
        let (t, w, l) = (hand.finger_thickness, hand.finger_width, hand.finger_length);
        let mut fingers = Vec::new();
        let mut pads = Vec::new();
        let mut joints = Vec::new();
        for sign in [1.0, -1.0] {
            let at = pose * Translation3::new(sign * half_opening, 0.0, 0.0);
            let finger = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(to_pose(&at))
                    .can_sleep(false),
            );
            let pad = world.insert_collider(
                ColliderBuilder::cuboid(t / 2.0, w / 2.0, l / 2.0)
                    .translation(Vector::new(sign * t / 2.0, 0.0, l / 2.0))
                    .collision_groups(groups)
                    .friction(hand.friction)
                    .friction_combine_rule(CoefficientCombineRule::Max)
                    .restitution(0.0)
                    .mass(FINGER_MASS)
                    .active_events(ActiveEvents::CONTACT_FORCE_EVENTS)
                    .contact_force_event_threshold(0.0),
                Some(finger),
            );
            let joint = PrismaticJointBuilder::new(Vector::new(sign, 0.0, 0.0))
                .limits([0.0, hand.max_opening / 2.0])
                .motor_model(MotorModel::ForceBased)
                .motor_position(half_opening, hand.finger_force / 0.002, 20.0)
                .motor_max_force(hand.finger_force)
                .contacts_enabled(false);
            joints.push(world.insert_impulse_joint(base, finger, joint));
            fingers.push(finger);
            pads.push(pad);
        }
        RapierWorld {
            world,
            bodies,
            base,
            fingers: [fingers[0], fingers[1]],
            pads: [pads[0], pads[1]],
            joints: [joints[0], joints[1]],
            hand_colliders: vec![palm, pads[0], pads[1]],
            friction_joints: Default::default(),
            hand: hand.clone(),
            closing: false,
            closing_speed: TrialConfig::default().closing_speed,
            time: 0.0,
            recorder: None,
        }
    }

    /// Runs one step; false when a body's state went non-finite.
    fn step(&mut self) -> bool {
        if self.closing {
            self.drive_fingers();
        }
        self.update_rolling_and_torsional_friction();
        self.world.step();
        self.time += DT;
        if let Some(mut r) = self.recorder.take() {
            r.offer(self.time, || self.poses());
            self.recorder = Some(r);
        }
        self.world.quarantine().is_empty()
    }

    /// Rolling and torsional friction, which rapier's contacts lack, solved
    /// with them: each touching pair of colliders of which one is an object's
    /// gets a joint between the two bodies that locks nothing, whose three
    /// angular velocity motors (target zero) resist the relative rotation
    /// about the pair's contact normal with up to `TORSIONAL_FRICTION` times
    /// the pair's normal force, and about the two tangents with up to
    /// `ROLLING_FRICTION` times it: Coulomb's law for torques, as MuJoCo's
    /// condim 6 has it, inside the same solve as the contacts. The normal
    /// force is the last step's. (Applied instead as angular impulses after
    /// each step, they let a brush balanced on two point contacts tip over
    /// within 0.1 s, where MuJoCo holds it.) Without them a cylinder lying on
    /// the table rolls off MuJoCo's rest (8 mm in a second for a battery),
    /// and a jar leaning on a bin's wall spins about the one point it stands on.
    fn update_rolling_and_torsional_friction(&mut self) {
        let mut touching: Vec<(PairKey, RigidBodyHandle, RigidBodyHandle, Vector, f64)> =
            Vec::new();
        for &(_, handle, _) in &self.bodies {
            let Some(body) = self.world.bodies.get(handle) else {
                continue;
            };
            for &c in body.colliders() {
                for pair in self.world.narrow_phase.contact_pairs_with(c) {
                    let (mut impulse, mut normal, mut ends) = (0.0, Vector::ZERO, None);
                    for m in pair.manifolds() {
                        let i: f64 = m.points.iter().map(|p| p.data.impulse).sum();
                        if i > 0.0 {
                            impulse += i;
                            normal += m.data.normal * i;
                            ends = m.data.rigid_body1.zip(m.data.rigid_body2);
                        }
                    }
                    if let Some((b1, b2)) = ends {
                        let key = (
                            pair.collider1.into_raw_parts(),
                            pair.collider2.into_raw_parts(),
                        );
                        touching.push((key, b1, b2, normal.normalize(), impulse / DT));
                    }
                }
            }
        }
        touching.sort_by_key(|t| t.0);
        touching.dedup_by_key(|t| t.0);
        let gone: Vec<PairKey> = self
            .friction_joints
            .keys()
            .filter(|k| touching.binary_search_by_key(k, |t| &t.0).is_err())
            .copied()
            .collect();
        for k in gone {
            if let Some(j) = self.friction_joints.remove(&k) {
                self.world.impulse_joints.remove(j, false);
            }
        }
        // A finger turns only with the palm (its prismatic joint locks its
        // rotation), so its pads' friction acts against the palm's kinematic
        // body itself rather than through that joint's iterative solve.
        let base = self.base;
        let rigid = |b: RigidBodyHandle| if self.fingers.contains(&b) { base } else { b };
        for (key, b1, b2, normal, force) in touching {
            let (b1, b2) = (rigid(b1), rigid(b2));
            let Some(body1) = self.world.bodies.get(b1) else {
                continue;
            };
            let frame = Pose::from_parts(
                Vector::ZERO,
                body1.rotation().inverse() * Rotation::from_rotation_arc(Vector::X, normal),
            );
            let joint = self
                .friction_joints
                .get(&key)
                .and_then(|&j| self.world.impulse_joints.get_mut(j, false));
            let data = match joint {
                Some(j) => &mut j.data,
                None => {
                    let j = self.world.impulse_joints.insert(
                        b1,
                        b2,
                        GenericJointBuilder::new(JointAxesMask::empty()).build(),
                        false,
                    );
                    self.friction_joints.insert(key, j);
                    match self.world.impulse_joints.get_mut(j, false) {
                        Some(j) => &mut j.data,
                        None => continue,
                    }
                }
            };
            data.set_local_frame1(frame);
            for (axis, arm) in [
                (JointAxis::AngX, TORSIONAL_FRICTION),
                (JointAxis::AngY, ROLLING_FRICTION),
                (JointAxis::AngZ, ROLLING_FRICTION),
            ] {
                data.set_motor_velocity(axis, 0.0, FRICTION_MOTOR_DAMPING);
                data.set_motor_max_force(axis, arm * force);
            }
        }
    }

    /// Every object's pose and the hand's (`gripper_base`, `gripper_finger_plus`, `gripper_finger_minus`).
    fn poses(&self) -> Vec<BodyPose> {
        let named = [
            ("gripper_base", self.base),
            ("gripper_finger_plus", self.fingers[0]),
            ("gripper_finger_minus", self.fingers[1]),
        ];
        self.bodies
            .iter()
            .map(|(n, h, _)| (n.as_str(), *h))
            .chain(named)
            .filter_map(|(n, h)| {
                let b = self.world.bodies.get(h)?;
                let (p, q) = (b.translation(), *b.rotation());
                Some((n.to_string(), [p.x, p.y, p.z], [q.w, q.x, q.y, q.z]))
            })
            .collect()
    }

    /// Whether two colliders' contact points reach zero distance.
    fn in_contact(pair: &ContactPair) -> bool {
        pair.manifolds()
            .iter()
            .any(|m| m.points.iter().any(|p| p.dist <= TOUCH))
    }

    /// Whether any part of the hand touches anything else.
    fn hand_touching(&self) -> bool {
        self.hand_colliders
            .iter()
            .any(|&c| self.world.contact_pairs_with(c).any(Self::in_contact))
    }

    /// The pads' contact normals (from the pad towards the body) with `body`.
    fn pad_touches(&self, body: Option<RigidBodyHandle>) -> [Option<Vector3<f64>>; 2] {
        self.pads.map(|pad| {
            let body = body?;
            self.world.contact_pairs_with(pad).find_map(|pair| {
                let other = if pair.collider1 == pad {
                    pair.collider2
                } else {
                    pair.collider1
                };
                if self.world.colliders.get(other)?.parent() != Some(body)
                    || !Self::in_contact(pair)
                {
                    return None;
                }
                let m = pair
                    .manifolds()
                    .iter()
                    .find(|m| m.points.iter().any(|p| p.dist <= TOUCH))?;
                let n = vec3(m.data.normal);
                Some(if pair.collider1 == pad { n } else { -n })
            })
        })
    }

    /// Whether each finger presses on something (its pad touching, so that
    /// [`RapierWorld::drive_fingers`] pushes with the full force) or is
    /// shut, and every body is slower than `rest_speed` (angular speeds
    /// times `ANGULAR_LEVER`), as MuJoCo's close decides it.
    fn squeezing_at_rest(&self, rest_speed: f64) -> bool {
        let Some(base) = self.world.bodies.get(self.base) else {
            return false;
        };
        let (origin, x) = (base.translation(), *base.rotation() * Vector::X);
        let pressing =
            self.fingers
                .iter()
                .zip(self.pads)
                .zip([1.0, -1.0])
                .all(|((&finger, pad), sign)| {
                    let shut = self
                        .world
                        .bodies
                        .get(finger)
                        .is_some_and(|b| (b.translation() - origin).dot(x) * sign < TOUCH);
                    shut || self.world.contact_pairs_with(pad).any(Self::in_contact)
                });
        pressing && self.fastest_speed() < rest_speed
    }

    /// The fastest speed of an object or finger (m/s), angular speeds
    /// times `ANGULAR_LEVER`, as MuJoCo's trial measures it.
    fn fastest_speed(&self) -> f64 {
        self.bodies
            .iter()
            .map(|b| b.1)
            .chain(self.fingers)
            .filter_map(|h| self.world.bodies.get(h))
            .map(|b| b.linvel().length().max(b.angvel().length() * ANGULAR_LEVER))
            .fold(0.0, f64::max)
    }

    /// Sets the base's pose for the next step (kinematic).
    fn move_base(&mut self, pose: &Isometry3<f64>) {
        if let Some(b) = self.world.bodies.get_mut(self.base) {
            b.set_next_kinematic_position(to_pose(pose));
        }
    }

    /// Closes both fingers: the holding motors let go, and from now on
    /// each step drives them ([`RapierWorld::drive_fingers`]).
    fn close(&mut self) {
        for j in self.joints {
            if let Some(joint) = self.world.impulse_joints.get_mut(j, true) {
                joint.data.set_motor_max_force(JointAxis::LinX, 0.0);
            }
        }
        self.closing = true;
    }

    /// A real gripper's grasp: each finger moves in at the closing speed
    /// (the force that reaches it in one step, within the limit) until its
    /// pad touches something, then presses with the force limit less the
    /// slide joint's damping (`FINGER_DAMPING`, as MuJoCo's joint has it).
    fn drive_fingers(&mut self) {
        let limit = self.hand.finger_force;
        let base_velocity = self
            .world
            .bodies
            .get(self.base)
            .map_or(Vector::ZERO, |b| b.linvel());
        let touching = self
            .pads
            .map(|pad| self.world.contact_pairs_with(pad).any(Self::in_contact));
        for ((finger, sign), touching) in self.fingers.into_iter().zip([1.0, -1.0]).zip(touching) {
            if let Some(b) = self.world.bodies.get_mut(finger) {
                let inward = *b.rotation() * Vector::new(-sign, 0.0, 0.0);
                let speed = (b.linvel() - base_velocity).dot(inward);
                let push = if touching {
                    // MuJoCo's slide joints damp the sliding: without it a
                    // held object drifted between the fingers at a constant
                    // few mm/s, the hold never at rest.
                    limit - crate::gripper::FINGER_DAMPING * speed
                } else {
                    (FINGER_MASS * (self.closing_speed - speed) / DT).clamp(-limit, limit)
                };
                b.reset_forces(true);
                b.add_force(inward * push, true);
            }
        }
    }

    /// The poses sampled along the trial (empty unless recorded).
    pub fn trajectory(&self) -> Trajectory {
        self.recorder
            .as_ref()
            .map(|r| r.trajectory.clone())
            .unwrap_or_default()
    }

    /// A named body's position (world, m).
    pub fn body_position(&self, name: &str) -> Option<Vector3<f64>> {
        let (_, h, _) = self.bodies.iter().find(|(n, _, _)| n == name)?;
        Some(vec3(self.world.bodies.get(*h)?.translation()))
    }

    /// Each finger's body position (world, m).
    pub fn finger_positions(&self) -> [Vector3<f64>; 2] {
        self.fingers.map(|f| {
            self.world
                .bodies
                .get(f)
                .map_or(Vector3::zeros(), |b| vec3(b.translation()))
        })
    }

    /// The contact force (N) each pad presses on the body `name` with,
    /// measured over one more step with the hand held where it is.
    pub fn pad_forces(&mut self, name: &str) -> [f64; 2] {
        let Some(body) = self.bodies.iter().find(|(n, _, _)| n == name).map(|b| b.1) else {
            return [0.0; 2];
        };
        let meter = PadForces {
            pads: self.pads,
            body,
            forces: std::sync::Mutex::new([0.0; 2]),
        };
        if let Some(b) = self.world.bodies.get(self.base) {
            let here = *b.position();
            if let Some(b) = self.world.bodies.get_mut(self.base) {
                b.set_next_kinematic_position(here);
            }
        }
        self.world.step_with_events(&(), &meter);
        meter.forces.into_inner().unwrap_or([0.0; 2])
    }

    fn rise(&self, handle: RigidBodyHandle, z0: f64) -> f64 {
        self.world
            .bodies
            .get(handle)
            .map_or(0.0, |b| b.translation().z - z0)
    }

    fn lifted(&self, config: &TrialConfig) -> Vec<String> {
        self.bodies
            .iter()
            .filter(|(_, h, z0)| self.rise(*h, *z0) >= config.success_rise)
            .map(|(n, _, _)| n.clone())
            .collect()
    }

    /// Steps `n` times, with `each` setting the hand before each step; Unstable on a non-finite state.
    fn run(
        &mut self,
        n: usize,
        mut each: impl FnMut(&mut Self, usize),
    ) -> std::result::Result<(), Outcome> {
        for k in 0..n {
            each(self, k);
            if !self.step() {
                return Err(Outcome::Unstable);
            }
        }
        Ok(())
    }
}

/// Collects the contact forces rapier reports between each pad and one body.
struct PadForces {
    pads: [ColliderHandle; 2],
    body: RigidBodyHandle,
    forces: std::sync::Mutex<[f64; 2]>,
}

impl EventHandler for PadForces {
    fn handle_collision_event(
        &self,
        _: &RigidBodySet,
        _: &ColliderSet,
        _: CollisionEvent,
        _: Option<&ContactPair>,
    ) {
    }

    fn handle_contact_force_event(
        &self,
        _: Real,
        _: &RigidBodySet,
        colliders: &ColliderSet,
        pair: &ContactPair,
        total_force_magnitude: Real,
    ) {
        for (k, pad) in self.pads.iter().enumerate() {
            let other = if pair.collider1 == *pad {
                pair.collider2
            } else if pair.collider2 == *pad {
                pair.collider1
            } else {
                continue;
            };
            if colliders.get(other).and_then(|c| c.parent()) == Some(self.body)
                && let Ok(mut f) = self.forces.lock()
            {
                f[k] += total_force_magnitude;
            }
        }
    }

    fn handle_soft_body_tear_event(&self, _: &SoftBodySet, _: &SoftBodyTearEvent) {}
}

/// Runs the trial of [`super::trial::run_trial`] in rapier: pre-grasp,
/// approach, close, lift and hold, judged by the same rules. `target` is a
/// body name of the spec ("world" for none).
pub fn run_trial(
    spec: &WorldSpec,
    hand: &GripperModel,
    grasp: &Grasp,
    target: &str,
    config: &TrialConfig,
) -> Result<(TrialResult, RapierWorld)> {
    run_trial_recorded(spec, hand, grasp, target, config, None)
}

/// [`run_trial`], sampling every body's pose every `record_every_s` seconds
/// when given (the trajectory is then in [`RapierWorld::trajectory`]).
pub fn run_trial_recorded(
    spec: &WorldSpec,
    hand: &GripperModel,
    grasp: &Grasp,
    target: &str,
    config: &TrialConfig,
    record_every_s: Option<f64>,
) -> Result<(TrialResult, RapierWorld)> {
    let pose = grasp.hand_pose(hand.finger_length).ok_or_else(|| {
        Error::Usage("degenerate grasp: zero approach, or closing axis along it".into())
    })?;
    let approach = pose.rotation * Vector3::z();
    let start = Isometry3::from_parts(
        Translation3::from(pose.translation.vector - approach * config.pregrasp_offset),
        pose.rotation,
    );
    let open = grasp.opening.clamp(0.0, hand.max_opening) / 2.0;
    let mut w = RapierWorld::new(spec, hand, &start, open);
    w.recorder = record_every_s.map(Recorder::new);
    w.closing_speed = config.closing_speed;
    let target_body = w.bodies.iter().find(|(n, _, _)| n == target).map(|b| b.1);
    let mut time = 0.0;
    let outcome = (|| -> std::result::Result<Outcome, Outcome> {
        // One step computes the contacts of the pre-grasp pose (rapier 0.36's
        // collision-only update before a first step trips its island manager).
        if !w.step() {
            return Err(Outcome::Unstable);
        }
        time += DT;
        if w.hand_touching() {
            return Err(Outcome::PregraspCollision);
        }
        // Approach at the trial speed, stopping on first contact.
        let travel = config.pregrasp_offset;
        let mut done = 0.0;
        while done < travel {
            done = (done + config.speed * DT).min(travel);
            let at = Isometry3::from_parts(
                Translation3::from(start.translation.vector + approach * done),
                start.rotation,
            );
            w.move_base(&at);
            if !w.step() {
                return Err(Outcome::Unstable);
            }
            time += DT;
            if w.hand_touching() {
                break;
            }
        }
        if travel - done > config.approach_tolerance {
            return Err(Outcome::ApproachCollision);
        }
        let here = start.translation.vector + approach * done;
        let hold = |w: &mut RapierWorld, z: f64| {
            w.move_base(&Isometry3::from_parts(
                Translation3::from(here + Vector3::z() * z),
                start.rotation,
            ))
        };
        // Close with the force limit.
        w.close();
        let mut touched = false;
        // Until `close_s`, or until the squeeze is at rest, as MuJoCo's close.
        let (mut rest, mut close_steps) = (RestWatch::new(DT), 0);
        for k in 1..=(config.close_s / DT).round() as usize {
            hold(&mut w, 0.0);
            if !w.step() {
                return Err(Outcome::Unstable);
            }
            close_steps = k;
            touched |= w.pad_touches(target_body).iter().any(Option::is_some);
            if rest.at_rest(k, || w.squeezing_at_rest(config.close_rest_speed)) {
                break;
            }
        }
        // Lift, then hold.
        let lift_steps = (config.lift / config.speed / DT).round() as usize;
        w.run(lift_steps, |w, k| {
            hold(w, config.lift * (k + 1) as f64 / lift_steps as f64)
        })?;
        // Until `hold_s`, or until the world is at rest, as MuJoCo's hold.
        let (mut rest, mut hold_steps) = (RestWatch::new(DT), 0);
        for k in 1..=(config.hold_s / DT).round() as usize {
            hold(&mut w, config.lift);
            if !w.step() {
                return Err(Outcome::Unstable);
            }
            hold_steps = k;
            if rest.at_rest(k, || w.fastest_speed() < config.hold_rest_speed) {
                break;
            }
        }
        time += (close_steps + lift_steps + hold_steps) as f64 * DT;
        let lifted = w.lifted(config);
        let held = match w.pad_touches(target_body) {
            [Some(a), Some(b)] => a.dot(&b) < -0.5,
            _ => false,
        };
        let up = lifted.iter().any(|n| n == target);
        Ok(if up && held {
            Outcome::Success
        } else if !lifted.is_empty() && !up {
            Outcome::WrongObject
        } else if touched {
            Outcome::Slipped
        } else {
            Outcome::NoContact
        })
    })()
    .unwrap_or_else(|early| early);
    let target_rise = target_body
        .and_then(|h| w.bodies.iter().find(|b| b.1 == h))
        .map_or(0.0, |&(_, h, z0)| w.rise(h, z0));
    let result = TrialResult {
        outcome,
        lifted: w.lifted(config),
        target_rise,
        simulated_s: time,
    };
    Ok((result, w))
}

/// The largest displacement (m) of any body after `seconds` of rapier
/// physics from the spec's poses, the hand parked far above: how far
/// MuJoCo's rest is from rapier's.
pub fn hold_still(spec: &WorldSpec, hand: &GripperModel, seconds: f64) -> f64 {
    let park = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 1.5),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    );
    let mut w = RapierWorld::new(spec, hand, &park, hand.max_opening / 2.0);
    let start: Vec<Vector3<f64>> = spec
        .bodies
        .iter()
        .map(|b| b.pose.translation.vector)
        .collect();
    for _ in 0..(seconds / DT).round() as usize {
        w.move_base(&park);
        if !w.step() {
            return f64::INFINITY;
        }
    }
    spec.bodies
        .iter()
        .zip(&start)
        .map(|(b, s)| {
            w.body_position(&b.name)
                .map_or(f64::INFINITY, |p| (p - s).norm())
        })
        .fold(0.0, f64::max)
}
