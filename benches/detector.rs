//! The detector, single-threaded: the whole pipeline and each stage, on a
//! rendered 640x480 clutter frame and on the real RealSense frame
//! tests/data/real/ucn/000000.

use criterion::{Criterion, criterion_group, criterion_main};
use edgegrasp::detector::{
    Detector, DetectorConfig, boundary, cloud, edges, gap, occlusion, segments, support,
};
use edgegrasp::gripper::GripperModel;
use edgegrasp::sensor::{Frame, read};
use edgegrasp::sim::mujoco::{Data, Model, RenderOptions, Renderer};
use std::hint::black_box;
use std::path::Path;

/// Six objects on a table under a Kinect-like camera (fx = 525 px), 20 degrees off vertical.
fn clutter_frame() -> Frame {
    let xml = r#"<mujoco><visual><global offwidth="640" offheight="480"/><map znear="0.01" zfar="50"/></visual>
      <statistic extent="1" center="0 0 0"/>
      <worldbody><light pos="0 0 2" dir="0 0 -1"/>
        <geom type="plane" size="2 2 .1" rgba=".55 .5 .45 1"/>
        <body pos="0 0 .015" euler="0 0 20"><geom type="box" size=".08 .025 .015" rgba=".8 .2 .1 1"/></body>
        <body pos=".1 .08 .05"><geom type="cylinder" size=".03 .05" rgba=".1 .3 .8 1"/></body>
        <body pos="-.1 .09 .02" euler="0 90 0"><geom type="cylinder" size=".02 .06" rgba=".9 .8 .1 1"/></body>
        <body pos=".12 -.08 .03"><geom type="box" size=".07 .06 .03" rgba=".3 .7 .3 1"/></body>
        <body pos="-.1 -.09 .1" euler="0 0 -30"><geom type="box" size=".03 .03 .1" rgba=".6 .3 .7 1"/></body>
        <body pos="-.02 .12 .012"><geom type="box" size=".05 .012 .012" rgba=".9 .9 .9 1"/></body>
        <camera name="cam" pos="0 -.222 .611" xyaxes="1 0 0 0 .94 .342" fovy="49.134"/>
      </worldbody></mujoco>"#;
    let model = Model::from_xml_str(xml).unwrap();
    let mut data = Data::new(&model).unwrap();
    let mut renderer = Renderer::new(&model).unwrap();
    edgegrasp::sim::render_camera(&mut renderer, &mut data, "cam", &RenderOptions::default())
        .unwrap()
        .frame
}

fn ucn_frame() -> Frame {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/real/ucn");
    read::read_frame(
        &d.join("000000-color.png"),
        &d.join("000000-depth.png"),
        &d.join("camera_params.json"),
        None,
    )
    .unwrap()
}

fn bench_frame(c: &mut Criterion, name: &str, frame: &Frame) {
    let config = DetectorConfig::default();
    let hand = GripperModel::franka_hand();
    let detector = Detector::new(config.clone(), hand.clone());
    let valid = frame.depth.iter().filter(|d| d.is_finite()).count();
    let mut group = c.benchmark_group(format!("detector_{name}_{valid}_points"));
    group.sample_size(20);
    group.bench_function("whole_pipeline", |b| {
        b.iter(|| black_box(detector.detect(frame)))
    });
    let cl = cloud::build_cloud(frame, &config);
    let seg = segments::grow_segments(&cl, &config);
    let sp = support::find_support(&cl, &config);
    let hyps = gap::gap_hypotheses(&cl, &seg.segments, sp.as_ref(), &hand, &config);
    let ed = edges::detect_edges(frame, &cl, &config);
    let lines: Vec<_> = hyps
        .iter()
        .map(|h| boundary::boundary_lines(&cl, &ed, h, sp.as_ref(), &hand, &config))
        .collect();
    group.bench_function("0_cloud_normals", |b| {
        b.iter(|| black_box(cloud::build_cloud(frame, &config)))
    });
    group.bench_function("1_segments", |b| {
        b.iter(|| black_box(segments::grow_segments(&cl, &config)))
    });
    group.bench_function("2a_support", |b| {
        b.iter(|| black_box(support::find_support(&cl, &config)))
    });
    group.bench_function("2_gap", |b| {
        b.iter(|| {
            black_box(gap::gap_hypotheses(
                &cl,
                &seg.segments,
                sp.as_ref(),
                &hand,
                &config,
            ))
        })
    });
    group.bench_function("3a_edges", |b| {
        b.iter(|| black_box(edges::detect_edges(frame, &cl, &config)))
    });
    group.bench_function("3b_boundary_lines", |b| {
        b.iter(|| {
            for h in &hyps {
                black_box(boundary::boundary_lines(
                    &cl,
                    &ed,
                    h,
                    sp.as_ref(),
                    &hand,
                    &config,
                ));
            }
        })
    });
    group.bench_function("4_occlusion", |b| {
        b.iter(|| {
            for (h, l) in hyps.iter().zip(&lines) {
                black_box(occlusion::occlusion_filter(
                    &cl,
                    h,
                    l,
                    sp.as_ref(),
                    &hand,
                    &config,
                ));
            }
        })
    });
    group.finish();
}

fn detector(c: &mut Criterion) {
    bench_frame(c, "rendered_clutter", &clutter_frame());
    bench_frame(c, "ucn_000000", &ucn_frame());
}

criterion_group!(benches, detector);
criterion_main!(benches);
