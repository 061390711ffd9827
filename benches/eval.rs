//! The whole of `eval` per scene on `scenes/smoke.toml` (generate and
//! settle, compile, render, detect, label and execute every hypothesis), and
//! the part of it before detection, so the per-scene overhead around the
//! detector and the trials is tracked (`cargo bench --bench eval`).

use criterion::{Criterion, criterion_group, criterion_main};
use edgegrasp::eval::run::{EvalConfig, evaluate_scene};
use edgegrasp::scene::generate::generate;
use edgegrasp::scene::suite::Suite;
use edgegrasp::sim::mujoco::Model;
use std::hint::black_box;
use std::path::Path;

fn eval(c: &mut Criterion) {
    let suite = Suite::from_file(Path::new("scenes/smoke.toml")).expect("scenes/smoke.toml");
    let config = EvalConfig::default();
    let mut group = c.benchmark_group("eval_smoke");
    group.sample_size(10);
    for index in 0..suite.len() {
        group.bench_function(format!("scene_{index}"), |b| {
            b.iter(|| black_box(evaluate_scene(&suite, index, &config).unwrap()))
        });
        // What a scene costs before the detector sees it: the scene generated
        // and settled, its model compiled, one RGB-D frame rendered with noise.
        group.bench_function(format!("scene_{index}_to_frame"), |b| {
            b.iter(|| {
                let scene = generate(&suite, index).unwrap();
                let model = Model::from_xml_str(&scene.mjcf()).unwrap();
                black_box(scene.render_with(&model, 0).unwrap())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, eval);
criterion_main!(benches);
