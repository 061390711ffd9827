//! Grasp trials (pre-grasp, approach, close, lift 10 cm, hold until at rest
//! or 0.5 s):
//! - `trial_packed_5_objects`: one trial in a settled 5-object packed scene,
//!   from above at its first object (a battery, lifted): 2.16 s simulated.
//! - `trial_pile_5_objects`: one completed trial on each of 20 settled
//!   5-object piles in turn, from above at the object nearest the middle
//!   whose trial runs to its judgement, the fingertips 2 cm below its top
//!   or at its middle, whichever is lower (PyBullet's side,
//!   `benches/reference/pybullet_trial.py`, grasps so, and its trials always
//!   run to the end): the mean over piles, to set beside that script's.
//! - `trial_pile_5_objects_script_protocol`: the same trials in that
//!   script's protocol (approach at 0.12 m/s, as its 2 mm moves of four
//!   4.2 ms steps go; a close of a fixed 0.5 s; lift at 0.12 m/s; no hold),
//!   so that the two engines are timed on the same simulated seconds.
//! - `trial_pile_5_objects_script_protocol_4ms`, `..._5ms`: those trials
//!   with 4 and 5 ms steps (`eval --timestep`), what a trial at 2x
//!   PyBullet's speed would take: the price in outcomes is in the README's
//!   "Benchmarks" (grasps slip more often from 4 ms on).

use criterion::{Criterion, criterion_group, criterion_main};
use edgegrasp::scene::{Scene, SceneObject, Suite, generate::generate};
use edgegrasp::sim::mujoco::{Data, Model};
use edgegrasp::sim::trial::{Grasp, Outcome, TrialConfig, run_trial};
use nalgebra::Point3;
use std::hint::black_box;

/// From above at `target`, closing along y, the fingertips 2 cm below its
/// top (the highest corner of its bounds in the settled orientation, as
/// PyBullet's side reads the top off the world AABB) but no higher than its
/// origin: the top of a tilted object is at one end, and fingers 2 cm below
/// it would close in the air above the middle.
fn top_down(target: &SceneObject) -> Grasp {
    let (lo, hi) = target.def.bounds();
    let pose = edgegrasp::geometry::pose_wxyz(target.pos, target.quat);
    let top = edgegrasp::geometry::box_corners(lo, hi)
        .iter()
        .map(|&c| (pose * Point3::from(c)).z)
        .fold(f64::MIN, f64::max);
    Grasp {
        tip: [
            target.pos[0],
            target.pos[1],
            (top - 0.02).min(target.pos[2]),
        ],
        approach: [0.0, 0.0, -1.0],
        closing: [0.0, 1.0, 0.0],
        opening: 0.08,
    }
}

/// Every scene of the suite.
fn scenes(toml: &str) -> Vec<Scene> {
    let suite = Suite::from_toml(toml).unwrap();
    (0..suite.len())
        .map(|i| generate(&suite, i).unwrap())
        .collect()
}

fn trial(c: &mut Criterion) {
    let config = TrialConfig::default();
    let packed = &scenes(
        "name = \"bench\"\nseed = 9\n[[groups]]\nmode = \"packed\"\nscenes = 1\nobjects = 5\nobject_set = [\"paper\"]\n",
    )[0];
    let model = Model::from_xml_str(&packed.mjcf()).unwrap();
    let target = &packed.objects[0];
    let grasp = top_down(target);
    let mut outcome = None;
    c.bench_function("trial_packed_5_objects", |b| {
        b.iter(|| {
            let mut data = Data::new(&model).unwrap();
            let r = run_trial(&mut data, &packed.gripper, &grasp, &target.body, &config).unwrap();
            outcome = Some((r.outcome, r.simulated_s));
            black_box(r)
        })
    });
    eprintln!(
        "trial (outcome, simulated s): {outcome:?} on {}",
        target.def.name
    );

    let piles = scenes(
        "name = \"piles\"\nseed = 3\n[[groups]]\nmode = \"pile\"\nscenes = 20\nobjects = 5\nobject_set = [\"paper\", \"primitives\"]\n",
    );
    // PyBullet's side stops its approach at a contact and goes on, so each of
    // its trials runs to the end; ours ends at an approach collision. Per
    // completed trial, then: in each pile the object nearest the middle
    // whose trial runs to its judgement (tried once, untimed).
    let mut trials: Vec<(Model, &Scene, &SceneObject, f64)> = piles
        .iter()
        .filter_map(|s| {
            let model = Model::from_xml_str(&s.mjcf()).unwrap();
            let middle = |o: &&SceneObject| o.pos[0].hypot(o.pos[1]);
            let mut order: Vec<&SceneObject> = s.objects.iter().collect();
            order.sort_by(|a, b| middle(a).total_cmp(&middle(b)));
            let (target, simulated) = order.into_iter().find_map(|o| {
                let mut data = Data::new(&model).unwrap();
                let r = run_trial(&mut data, &s.gripper, &top_down(o), &o.body, &config).unwrap();
                let ended_early = matches!(
                    r.outcome,
                    Outcome::PregraspCollision | Outcome::ApproachCollision | Outcome::Unstable
                );
                (!ended_early).then_some((o, r.simulated_s))
            })?;
            Some((model, s, target, simulated))
        })
        .collect();
    eprintln!(
        "completed trials: {} piles of {}, {:.2} s simulated on average",
        trials.len(),
        piles.len(),
        trials.iter().map(|t| t.3).sum::<f64>() / trials.len() as f64
    );
    let script = script_protocol();
    bench_piles(c, "trial_pile_5_objects", &config, &mut trials);
    let at_2ms = bench_piles(
        c,
        "trial_pile_5_objects_script_protocol",
        &script,
        &mut trials,
    );
    for timestep in [0.004, 0.005] {
        let longer = TrialConfig {
            timestep,
            ..script.clone()
        };
        let name = format!(
            "trial_pile_5_objects_script_protocol_{}ms",
            (timestep * 1e3).round()
        );
        let outcomes = bench_piles(c, &name, &longer, &mut trials);
        let both: Vec<_> = outcomes
            .iter()
            .zip(&at_2ms)
            .filter_map(|(a, b)| a.zip(*b))
            .collect();
        if !both.is_empty() {
            let changed = both.iter().filter(|(a, b)| a != b).count();
            eprintln!(
                "{name}: {changed} of {} outcomes differ from the 2 ms steps'",
                both.len()
            );
        }
    }
}

/// The completed pile trials in turn, `config.timestep` apart, as one
/// bench: each pile's last outcome (None for all when the bench is
/// filtered out).
fn bench_piles(
    c: &mut Criterion,
    name: &str,
    config: &TrialConfig,
    trials: &mut [(Model, &Scene, &SceneObject, f64)],
) -> Vec<Option<Outcome>> {
    for (model, ..) in trials.iter_mut() {
        model.set_timestep(config.timestep).unwrap();
    }
    let mut outcomes = vec![None; trials.len()];
    let (mut next, mut simulated, mut runs) = (0, 0.0, 0usize);
    c.bench_function(name, |b| {
        b.iter(|| {
            let (model, scene, target, _) = &trials[next];
            let mut data = Data::new(model).unwrap();
            let grasp = top_down(target);
            let r = run_trial(&mut data, &scene.gripper, &grasp, &target.body, config).unwrap();
            outcomes[next] = Some(r.outcome);
            next = (next + 1) % trials.len();
            (simulated, runs) = (simulated + r.simulated_s, runs + 1);
            black_box(r)
        })
    });
    if runs > 0 {
        eprintln!(
            "{name}: {:.2} s simulated a trial on average",
            simulated / runs as f64
        );
    }
    outcomes
}

/// `benches/reference/pybullet_trial.py`'s protocol: its moves go 2 mm in
/// four 1/240 s steps (0.12 m/s), its close lasts 0.5 s whatever happens,
/// and it judges at the top of the lift.
fn script_protocol() -> TrialConfig {
    TrialConfig {
        speed: 0.002 / (4.0 / 240.0),
        close_s: 0.5,
        close_rest_speed: 0.0,
        hold_s: 0.0,
        ..TrialConfig::default()
    }
}

criterion_group!(benches, trial);
criterion_main!(benches);
