//! One 640x480 RGB-D render with read-back, on the backend MUJOCO_GL picks
//! (run once per backend: `MUJOCO_GL=egl cargo bench --bench render`, then osmesa),
//! and the sensor noise `eval` adds to such a frame (Kinect v1 depth, colour).

use criterion::{Criterion, criterion_group, criterion_main};
use edgegrasp::sensor::noise::{self, DepthNoise, NoiseModel};
use edgegrasp::sim::mujoco::{Data, Model, RenderOptions, Renderer, gl_backend};
use std::hint::black_box;
use std::path::Path;

fn render(c: &mut Criterion) {
    let mut model = Model::from_file(Path::new("scenes/demo.xml")).expect("scenes/demo.xml");
    model.set_offscreen_size(640, 480).unwrap();
    let mut data = Data::new(&model).unwrap();
    let mut renderer = Renderer::new(&model).expect("an off-screen GL context");
    let camera = model
        .id(edgegrasp::sim::mujoco::ObjectKind::Camera, "oblique")
        .unwrap();
    let backend = gl_backend().unwrap();
    let mut group = c.benchmark_group(format!("render_640x480_{backend}"));
    group.sample_size(30);
    let rgbd = RenderOptions {
        segmentation: false,
        ..Default::default()
    };
    group.bench_function("rgbd", |b| {
        b.iter(|| black_box(renderer.render(&mut data, camera, &rgbd).unwrap()))
    });
    let with_seg = RenderOptions::default();
    group.bench_function("rgbd_segmentation", |b| {
        b.iter(|| black_box(renderer.render(&mut data, camera, &with_seg).unwrap()))
    });
    let shadows = RenderOptions {
        shadows: true,
        segmentation: false,
        ..Default::default()
    };
    group.bench_function("rgbd_shadows", |b| {
        b.iter(|| black_box(renderer.render(&mut data, camera, &shadows).unwrap()))
    });
    group.finish();

    let frame = edgegrasp::sim::render_camera(&mut renderer, &mut data, "oblique", &rgbd)
        .unwrap()
        .frame;
    let kinect = NoiseModel {
        depth: DepthNoise::KinectV1,
        color_sigma: 2.0,
    };
    let mut seed = 0;
    c.bench_function("noise_kinect_v1_640x480", |b| {
        b.iter(|| {
            seed += 1;
            black_box(noise::apply(&frame, &kinect, seed))
        })
    });
}

criterion_group!(benches, render);
criterion_main!(benches);
