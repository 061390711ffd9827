//! Scene generation: scene N of a suite, from its seed alone. Objects are
//! placed by the group's mode and settled in MuJoCo until at rest (bounded
//! time); objects that leave the support are removed and reported.

use super::mjcf::{self, BIN_INNER, TABLE_HALF};
use super::objects::{self, ObjectDef};
use super::suite::{Group, Mode, Suite, Support};
use super::{Scene, SceneCamera, SceneObject, SettleReport, uniform};
use crate::error::{Error, Result};
use crate::gripper::GripperModel;
use crate::sensor::camera::CameraPreset;
use crate::sim::mujoco::{Data, Model, ObjectKind};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

/// Objects count as at rest below this speed (m/s) (angular speed times 5 cm counts too).
pub const REST_SPEED: f64 = 1e-3;
/// The coarse settling phase ends below this speed (m/s): its long steps
/// and soft contacts leave a pile trembling at a few mm/s, which the fine
/// phase stills.
pub const NEARLY_AT_REST_SPEED: f64 = 5e-3;
/// The drop box goes once its contents are slower than this (m/s): VGN's
/// rest speed for its drop box. The pile settles again without it, so
/// what still creeps (a cylinder sliding down a wall at 1 cm/s for seconds)
/// need not stop first.
pub const DROP_BOX_REST_SPEED: f64 = 1e-2;
/// Longest settling phase (simulated s).
pub const MAX_SETTLE_S: f64 = 5.0;
/// Clearance kept between objects placed side by side (m).
pub const PLACEMENT_MARGIN: f64 = 0.005;

fn quat(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

fn pose_of(o: &SceneObject) -> Isometry3<f64> {
    crate::geometry::pose_wxyz(o.pos, o.quat)
}

/// Lowest point of an object at an orientation, relative to its frame origin (m).
fn bottom(def: &ObjectDef, rotation: &UnitQuaternion<f64>) -> f64 {
    let (lo, hi) = def.bounds();
    crate::geometry::box_corners(lo, hi)
        .iter()
        .map(|&c| (rotation * Point3::from(c)).z)
        .fold(f64::MAX, f64::min)
}

/// A uniformly random rotation (Shoemake).
fn random_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    let (u1, u2, u3) = (uniform(rng), uniform(rng), uniform(rng));
    let tau = 2.0 * std::f64::consts::PI;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    UnitQuaternion::from_quaternion(Quaternion::new(
        b * (tau * u3).cos(),
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
    ))
}

fn yaw(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(
        &Vector3::z_axis(),
        2.0 * std::f64::consts::PI * uniform(rng),
    )
}

/// MuJoCo camera axes (x right, y up) for a camera at `pos` looking at `target`;
/// `azimuth` fixes the roll when looking straight down.
pub fn look_at(pos: Vector3<f64>, target: Vector3<f64>, azimuth: f64) -> [f64; 6] {
    let back = (pos - target).normalize();
    let x = Vector3::new(-azimuth.sin(), azimuth.cos(), 0.0);
    let x = (x - back * x.dot(&back)).normalize();
    let y = back.cross(&x);
    [x.x, x.y, x.z, y.x, y.y, y.z]
}

/// A camera of the group's preset on the spherical cap over the workspace centre.
fn draw_camera(group: &Group, rng: &mut ChaCha8Rng) -> SceneCamera {
    let preset = CameraPreset::by_name(&group.camera).expect("validated preset");
    let [d0, d1] = group.camera_distance;
    let [p0, p1] = group.camera_polar_deg;
    let r = d0 + (d1 - d0) * uniform(rng);
    let theta = (p0 + (p1 - p0) * uniform(rng)).to_radians();
    let phi = 2.0 * std::f64::consts::PI * uniform(rng);
    let pos = Vector3::new(
        r * theta.sin() * phi.cos(),
        r * theta.sin() * phi.sin(),
        r * theta.cos(),
    );
    SceneCamera {
        preset: preset.name.into(),
        pos: pos.into(),
        xyaxes: look_at(pos, Vector3::zeros(), phi),
        fovy_deg: preset.fovy_deg(),
        width: preset.width,
        height: preset.height,
    }
}

/// The objects of one scene, drawn from the group's set.
fn draw_objects(group: &Group, within: usize, rng: &mut ChaCha8Rng) -> Vec<ObjectDef> {
    let candidates = group.candidates();
    if group.mode == Mode::Single {
        // Every object in turn, then again in its next resting pose.
        let name = &candidates[within % candidates.len()];
        return vec![lookup(name, 0, rng)];
    }
    let (lo, hi) = group.objects.bounds();
    let n = lo + ((hi - lo + 1) as f64 * uniform(rng)) as usize;
    (0..n.min(hi))
        .map(|k| {
            let pick =
                ((candidates.len() as f64 * uniform(rng)) as usize).min(candidates.len() - 1);
            lookup(&candidates[pick], k, rng)
        })
        .collect()
}

fn lookup(name: &str, k: usize, rng: &mut ChaCha8Rng) -> ObjectDef {
    if name == objects::PRIMITIVES {
        objects::random_primitive(rng, k)
    } else {
        objects::by_name(name).expect("validated object name")
    }
}

/// Draws an object's orientation and the height of its frame origin.
pub type Orient<'a> = dyn FnMut(&ObjectDef, &mut ChaCha8Rng) -> (UnitQuaternion<f64>, f64) + 'a;

/// Rejection-samples each object into the region `half` (x, y) at heights
/// `z` free of overlap with those placed before it; returns the placed
/// objects and the names of those that found no room.
pub fn place(
    defs: Vec<ObjectDef>,
    half: [f64; 2],
    rng: &mut ChaCha8Rng,
    orient: &mut Orient<'_>,
) -> (Vec<SceneObject>, Vec<String>) {
    let mut placed: Vec<(SceneObject, objects::ObjectDef)> = Vec::new();
    let mut removed = Vec::new();
    for def in defs {
        let shape = def.shape();
        let mut done = false;
        for _ in 0..300 {
            let (rotation, z) = orient(&def, rng);
            let x = half[0] * (2.0 * uniform(rng) - 1.0);
            let y = half[1] * (2.0 * uniform(rng) - 1.0);
            let pose = Isometry3::from_parts(Translation3::new(x, y, z), rotation);
            let clear = placed
                .iter()
                .all(|(o, d)| !shape.near(&pose, &d.shape(), &pose_of(o), PLACEMENT_MARGIN));
            if clear {
                let body = format!("obj_{}", placed.len());
                placed.push((
                    SceneObject {
                        body,
                        def: def.clone(),
                        pos: [x, y, z],
                        quat: quat(&rotation),
                    },
                    def.clone(),
                ));
                done = true;
                break;
            }
        }
        if !done {
            removed.push(def.name.clone());
        }
    }
    (placed.into_iter().map(|(o, _)| o).collect(), removed)
}

/// Packed placement: upright (each object's first resting pose), random yaw,
/// 1 mm above the table, rejection-sampled over the workspace free of overlap.
pub fn place_packed(defs: Vec<ObjectDef>, rng: &mut ChaCha8Rng) -> (Vec<SceneObject>, Vec<String>) {
    place(defs, [0.17, 0.12], rng, &mut |d, r| {
        let q = yaw(r) * crate::geometry::quat_wxyz(d.rest_poses[0]);
        (q, 0.001 - bottom(d, &q))
    })
}

/// Time step of settling's first, coarse phase (s): three times the scene's
/// 2 ms. A step costs the same at any size, so the coarse phase takes a
/// third of the steps; MuJoCo softens the 5 ms contacts to 2 steps (12 ms)
/// there, which the fine phase then stiffens again. (At 8 ms the softer
/// contacts took a third longer to come to rest, in simulated time.)
pub const COARSE_SETTLE_TIMESTEP: f64 = 0.006;

/// Friction impedance ratio of the coarse phase: MuJoCo's default 1, where
/// the scene's 10 (friction as stiff as it can be, for the trials' grip)
/// costs a fifth more Newton iterations a step. The fine phase restores it.
pub const COARSE_SETTLE_IMPRATIO: f64 = 1.0;

/// Which phases of settling to run.
#[derive(Clone, Copy, PartialEq)]
enum Phases {
    /// Only the coarse phase: for a drop box, whose contents settle again once it goes.
    Coarse,
    /// The coarse phase, then the fine one.
    CoarseThenFine,
}

/// Settles the scene in up to two phases, each for at most `MAX_SETTLE_S`: at
/// `COARSE_SETTLE_TIMESTEP` and `COARSE_SETTLE_IMPRATIO` until nearly at
/// rest (in a drop box, until `DROP_BOX_REST_SPEED`), then, from that
/// state, with the scene's own settings until at rest,
/// so the poses rest under the contacts the trials use. Returns the settled
/// poses, the simulated time and the last maximum speed.
fn settle(
    support: Support,
    objects: &[SceneObject],
    drop_box: Option<[f64; 2]>,
    phases: Phases,
    camera: &SceneCamera,
    gripper: &GripperModel,
) -> Result<(Vec<SceneObject>, f64, f64)> {
    let xml = mjcf::scene_mjcf(&support, objects, drop_box, camera, gripper);
    let mut model = Model::from_xml_str(&xml)?;
    let (fine, impratio) = (model.timestep(), model.impratio());
    model.set_timestep(COARSE_SETTLE_TIMESTEP)?;
    model.set_impratio(COARSE_SETTLE_IMPRATIO)?;
    let mut data = Data::new(&model)?;
    let coarse_rest = match phases {
        Phases::Coarse => DROP_BOX_REST_SPEED,
        Phases::CoarseThenFine => NEARLY_AT_REST_SPEED,
    };
    let (mut total, mut speed) = step_until_at_rest(&mut data, objects.len(), coarse_rest)?;
    if phases == Phases::CoarseThenFine {
        let (qpos, qvel) = (data.qpos().to_vec(), data.qvel().to_vec());
        drop(data);
        model.set_timestep(fine)?;
        model.set_impratio(impratio)?;
        data = Data::new(&model)?;
        data.qpos_mut().copy_from_slice(&qpos);
        data.qvel_mut().copy_from_slice(&qvel);
        data.forward();
        let (t, s) = step_until_at_rest(&mut data, objects.len(), REST_SPEED)?;
        total += t;
        speed = s;
    } else {
        // The poses of the state handed on (a step leaves them one step behind).
        data.forward();
    }
    let settled = objects
        .iter()
        .map(|o| {
            let b = model.id(ObjectKind::Body, &o.body).expect("object body");
            SceneObject {
                pos: data.body_pos(b),
                quat: data.body_quat(b),
                ..o.clone()
            }
        })
        .collect();
    Ok((settled, total, speed))
}

/// Steps until the first `objects` free bodies have been slower than
/// `rest_speed` at two checks 50 ms apart, or for `MAX_SETTLE_S`. Returns the
/// simulated time and the last maximum speed.
fn step_until_at_rest(data: &mut Data, objects: usize, rest_speed: f64) -> Result<(f64, f64)> {
    let (mut t, mut calm) = (0.0, 0);
    let mut speed = f64::MAX;
    while t < MAX_SETTLE_S && calm < 2 {
        data.step_for(0.05)
            .map_err(|w| Error::MuJoCo(format!("settling diverged: {w}")))?;
        t += 0.05;
        speed = (0..objects)
            .map(|k| {
                let v = &data.qvel()[6 * k..6 * k + 6];
                let lin = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                let ang = (v[3] * v[3] + v[4] * v[4] + v[5] * v[5]).sqrt()
                    * crate::sim::trial::ANGULAR_LEVER;
                lin.max(ang)
            })
            .fold(0.0, f64::max);
        calm = if speed < rest_speed { calm + 1 } else { 0 };
    }
    Ok((t, speed))
}

/// Whether an object still stands on the support.
fn on_support(o: &SceneObject) -> bool {
    let [x, y, z] = o.pos;
    z > -0.02 && x.abs() < TABLE_HALF[0] && y.abs() < TABLE_HALF[1]
}

/// Scene `index` of a suite.
pub fn generate(suite: &Suite, index: usize) -> Result<Scene> {
    let (group, within) = suite.group_of(index).ok_or_else(|| {
        Error::Usage(format!(
            "suite '{}' has {} scenes; index {index} is past its end",
            suite.name,
            suite.len()
        ))
    })?;
    let seed = suite.scene_seed(index);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let camera = draw_camera(group, &mut rng);
    let gripper = GripperModel::preset(&group.gripper).expect("validated gripper");
    let defs = draw_objects(group, within, &mut rng);
    let support = group.support();
    let (objects, mut removed) = place_objects(group, within, defs, &mut rng);
    let (settled, total, speed) = settle_scene(group, objects, &mut removed, &camera, &gripper)?;
    Ok(Scene {
        suite: suite.name.clone(),
        index,
        seed,
        mode: group.mode,
        support,
        objects: settled,
        removed,
        camera,
        noise: group.noise.clone(),
        gripper,
        settle: SettleReport {
            simulated_s: total,
            max_speed: speed,
            at_rest: speed < REST_SPEED,
        },
    })
}

/// Initial poses (before settling) of the drawn objects by the group's
/// mode, and the names of those that found no place.
fn place_objects(
    group: &Group,
    within: usize,
    defs: Vec<ObjectDef>,
    rng: &mut ChaCha8Rng,
) -> (Vec<SceneObject>, Vec<String>) {
    match group.mode {
        Mode::Single => {
            let rest_index = within / group.candidates().len();
            place(defs, [0.03, 0.03], rng, &mut |d, r| {
                let rest =
                    crate::geometry::quat_wxyz(d.rest_poses[rest_index % d.rest_poses.len()]);
                let q = yaw(r) * rest;
                (q, 0.001 - bottom(d, &q))
            })
        }
        Mode::Packed => place_packed(defs, rng),
        Mode::Pile | Mode::Bin => {
            // Dropped from 0.1-0.3 m; a crowded drop box stacks the later objects higher.
            let mut k = 0;
            place(defs, [0.09, 0.07], rng, &mut |d, r| {
                let q = random_rotation(r);
                k += 1;
                (
                    q,
                    0.1 + (0.2 + 0.01 * k as f64) * uniform(r) - bottom(d, &q),
                )
            })
        }
    }
}

/// Settles the placed objects (in the drop box for a pile or bin); then the
/// drop box goes, what fell off goes (named in `removed`), and the rest
/// settles again. Returns the settled objects, the simulated time and the
/// last maximum speed.
fn settle_scene(
    group: &Group,
    objects: Vec<SceneObject>,
    removed: &mut Vec<String>,
    camera: &SceneCamera,
    gripper: &GripperModel,
) -> Result<(Vec<SceneObject>, f64, f64)> {
    let support = group.support();
    let drop_box = match group.mode {
        Mode::Pile => Some([0.12, 0.1]),
        Mode::Bin => Some(BIN_INNER),
        Mode::Single | Mode::Packed => None,
    };
    let phases = match drop_box {
        Some(_) => Phases::Coarse,
        None => Phases::CoarseThenFine,
    };
    let (settled, mut total, mut speed) =
        settle(support, &objects, drop_box, phases, camera, gripper)?;
    if drop_box.is_none() && settled.iter().all(on_support) {
        return Ok((settled, total, speed));
    }
    let settled = keep_on_support(settled, removed);
    let (again, t, s) = settle(
        support,
        &settled,
        None,
        Phases::CoarseThenFine,
        camera,
        gripper,
    )?;
    total += t;
    speed = s;
    Ok((keep_on_support(again, removed), total, speed))
}

/// The world after a grasp attempt: `objects`, where the attempt left them,
/// settled on the scene's support (starting at rest); the names of those
/// that left it go to `removed`.
pub fn resettle(
    scene: &Scene,
    objects: Vec<SceneObject>,
    removed: &mut Vec<String>,
) -> Result<(Vec<SceneObject>, SettleReport)> {
    let (settled, t, speed) = settle(
        scene.support,
        &objects,
        None,
        Phases::CoarseThenFine,
        &scene.camera,
        &scene.gripper,
    )?;
    let report = SettleReport {
        simulated_s: t,
        max_speed: speed,
        at_rest: speed < REST_SPEED,
    };
    Ok((keep_on_support(settled, removed), report))
}

/// The objects still on the support, bodies renumbered; the others' names
/// go to `removed`.
fn keep_on_support(objects: Vec<SceneObject>, removed: &mut Vec<String>) -> Vec<SceneObject> {
    let (mut kept, fell): (Vec<_>, Vec<_>) = objects.into_iter().partition(on_support);
    removed.extend(fell.into_iter().map(|o| o.def.name));
    for (k, o) in kept.iter_mut().enumerate() {
        o.body = format!("obj_{k}");
    }
    kept
}
