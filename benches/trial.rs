//! Grasp trials (pre-grasp, approach, close, lift 10 cm, hold until at rest
//! or 0.5 s):
//! - `trial_packed_5_objects`: one trial in a settled 5-object packed scene;
//!   the grasp slips, so its close runs the whole 0.6 s, and the trial
//!   2.16 s simulated.
//! - `trial_pile_5_objects`: one trial on each of 20 settled 5-object piles
//!   in turn, from above at the object nearest the middle, the fingertips
//!   2 cm below its top (PyBullet's side, `benches/reference/pybullet_trial.py`,
//!   grasps so): the mean over piles, to set beside that script's.

use criterion::{Criterion, criterion_group, criterion_main};
use edgegrasp::scene::{Scene, SceneObject, Suite, generate::generate};
use edgegrasp::sim::mujoco::{Data, Model};
use edgegrasp::sim::trial::{Grasp, TrialConfig, run_trial};
use std::hint::black_box;

/// From above at `target`, the fingertips 2 cm below its top, closing along y.
fn top_down(target: &SceneObject) -> Grasp {
    let (lo, hi) = target.def.bounds();
    let top = target.pos[2] + (hi - lo).z / 2.0;
    Grasp {
        tip: [target.pos[0], target.pos[1], top - 0.02],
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
            outcome = Some(r.outcome);
            black_box(r)
        })
    });
    eprintln!("trial outcome: {outcome:?} on {}", target.def.name);

    let piles = scenes(
        "name = \"piles\"\nseed = 3\n[[groups]]\nmode = \"pile\"\nscenes = 20\nobjects = 5\nobject_set = [\"paper\", \"primitives\"]\n",
    );
    let trials: Vec<(Model, &Scene, &SceneObject)> = piles
        .iter()
        .map(|s| {
            let middle = |o: &&SceneObject| o.pos[0].hypot(o.pos[1]);
            let target = s
                .objects
                .iter()
                .min_by(|a, b| middle(a).total_cmp(&middle(b)));
            (Model::from_xml_str(&s.mjcf()).unwrap(), s, target.unwrap())
        })
        .collect();
    let mut next = 0;
    c.bench_function("trial_pile_5_objects", |b| {
        b.iter(|| {
            let (model, scene, target) = &trials[next];
            next = (next + 1) % trials.len();
            let mut data = Data::new(model).unwrap();
            let grasp = top_down(target);
            black_box(run_trial(&mut data, &scene.gripper, &grasp, &target.body, &config).unwrap())
        })
    });
}

criterion_group!(benches, trial);
criterion_main!(benches);
