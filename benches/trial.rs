//! One complete grasp trial (pre-grasp, approach, close, lift 10 cm, hold
//! until at rest or 0.5 s) in a settled 5-object packed scene: the grasp
//! slips, so its close runs the whole 0.6 s, and the trial 2.16 s simulated.

use criterion::{Criterion, criterion_group, criterion_main};
use edgegrasp::scene::{Suite, generate::generate};
use edgegrasp::sim::mujoco::{Data, Model};
use edgegrasp::sim::trial::{Grasp, TrialConfig, run_trial};
use std::hint::black_box;

fn trial(c: &mut Criterion) {
    let suite = Suite::from_toml(
        "name = \"bench\"\nseed = 9\n[[groups]]\nmode = \"packed\"\nobjects = 5\nobject_set = [\"paper\"]\n",
    )
    .unwrap();
    let scene = generate(&suite, 0).unwrap();
    let model = Model::from_xml_str(&scene.mjcf()).unwrap();
    let target = &scene.objects[0];
    let (lo, hi) = target.def.bounds();
    let top = target.pos[2] + (hi - lo).z / 2.0;
    let grasp = Grasp {
        tip: [target.pos[0], target.pos[1], top - 0.02],
        approach: [0.0, 0.0, -1.0],
        closing: [0.0, 1.0, 0.0],
        opening: 0.08,
    };
    let config = TrialConfig::default();
    let mut outcome = None;
    c.bench_function("trial_packed_5_objects", |b| {
        b.iter(|| {
            let mut data = Data::new(&model).unwrap();
            let r = run_trial(&mut data, &scene.gripper, &grasp, &target.body, &config).unwrap();
            outcome = Some(r.outcome);
            black_box(r)
        })
    });
    eprintln!("trial outcome: {outcome:?} on {}", target.def.name);
}

criterion_group!(benches, trial);
criterion_main!(benches);
