//! Scene generation with settling: 5-object and 15-object piles (drop box,
//! settle, box removed, settle again), single-threaded, each of 20 scenes in
//! turn: piles differ several-fold in how long they take to come to rest,
//! so the mean over 20 is what `benches/reference/pybullet_trial.py`'s mean
//! over its seeds compares with.

use criterion::{Criterion, criterion_group, criterion_main};
use edgegrasp::scene::{Suite, generate::generate};
use std::hint::black_box;

fn pile(n: usize) -> Suite {
    Suite::from_toml(&format!(
        r#"name = "pile{n}"
seed = 3
[[groups]]
mode = "pile"
scenes = 20
objects = {n}
object_set = ["paper", "primitives"]"#
    ))
    .unwrap()
}

fn scenes(c: &mut Criterion) {
    let mut group = c.benchmark_group("scene_generation");
    group.sample_size(10);
    for n in [5, 15] {
        let suite = pile(n);
        let mut index = 0;
        group.bench_function(format!("pile_{n}_objects"), |b| {
            b.iter(|| {
                index = (index + 1) % suite.len();
                black_box(generate(&suite, index).unwrap())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, scenes);
criterion_main!(benches);
