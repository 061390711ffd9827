//! Small objects under sensor noise: every pixel of a 26 mm battery's top is
//! near a depth discontinuity, so its normals come from the edge window. A
//! window too small for the noise leaves them ragged by tens of degrees and
//! region growing never takes the face (the battery got no hypothesis at all).

mod common;

use nalgebra::{Point3, Vector3};

/// A standing cylinder of `radius` and height `2 half`, with a cap of radius
/// `cap` (0: none) on it, seen at 0.6 m through Kinect v1 noise: the share
/// of its top face's pixels (the ring round the cap) in its largest segment,
/// and in any segment.
fn top_face_share(radius: f64, half: f64, cap: f64, seed: u64) -> (f64, f64) {
    let cap_geom = if cap > 0.0 {
        format!(
            r#"<geom type="cylinder" size="{cap} 0.012" pos="0 0 {}" rgba=".9 .4 .1 1"/>"#,
            half + 0.012
        )
    } else {
        String::new()
    };
    let body = format!(
        r#"<body pos="0 0 {half}"><geom type="cylinder" size="{radius} {half}" rgba=".95 .85 .2 1"/>{cap_geom}</body>"#
    );
    let cam = common::camera_looking_down([0.0, 0.0, 2.0 * half], 0.6, 20.0);
    let view = common::render_xml(&common::world(640, 480, &body, &cam.xml("cam")), "cam");
    let frame = common::kinect_noise(&view.frame, seed);
    let stages = common::stages(&frame);
    let world_from_camera = frame.world_from_camera.unwrap();
    let on_top = |p: Vector3<f32>| {
        let q = world_from_camera * Point3::from(p.cast::<f64>());
        let r = q.x.hypot(q.y);
        (q.z - 2.0 * half).abs() < 0.004 && r < radius - 0.002 && r > cap + 0.002
    };
    let top: Vec<usize> = (0..stages.cloud.len())
        .filter(|&i| stages.cloud.is_valid(i) && on_top(stages.cloud.point(i)))
        .collect();
    assert!(top.len() > 200, "the top disc is seen ({} px)", top.len());
    let mut counts = std::collections::HashMap::new();
    for &i in &top {
        *counts
            .entry(stages.segmentation.labels[i])
            .or_insert(0usize) += 1;
    }
    counts.remove(&edgegrasp::detector::segments::UNSEGMENTED);
    let largest = counts.values().copied().max().unwrap_or(0);
    let segmented: usize = counts.values().sum();
    let n = top.len() as f64;
    (largest as f64 / n, segmented as f64 / n)
}

#[test]
fn a_batterys_top_is_one_segment_through_kinect_noise() {
    for seed in [1, 2, 3] {
        let (share, _) = top_face_share(0.013, 0.025, 0.0, seed);
        assert!(
            share > 0.6,
            "seed {seed}: only {:.0} % of the battery's top in one segment",
            100.0 * share
        );
    }
}

#[test]
fn a_glue_bottles_shoulder_round_its_cap_is_segmented_through_kinect_noise() {
    // A ring 14 mm wide: it may part at the cap's shadow, but most of it is
    // in segments a hypothesis can start from.
    for seed in [1, 2, 3] {
        let (largest, segmented) = top_face_share(0.025, 0.05, 0.011, seed);
        assert!(
            segmented > 0.5 && largest > 0.25,
            "seed {seed}: {:.0} % of the ring round the cap segmented, {:.0} % in one segment",
            100.0 * segmented,
            100.0 * largest
        );
    }
}
