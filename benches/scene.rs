//! Scene generation with settling: a 5-object and a 15-object pile (drop box,
//! settle, box removed, settle again), single-threaded.

use criterion::{Criterion, criterion_group, criterion_main};
use edgegrasp::scene::{Suite, generate::generate};
use std::hint::black_box;

fn pile(n: usize) -> Suite {
    Suite::from_toml(&format!(
        r#"name = "pile{n}"
seed = 3
[[groups]]
mode = "pile"
scenes = 4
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
