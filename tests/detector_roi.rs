//! A region of interest (the paper's object bounding box) in the detector's
//! config: two boxes on a table, a region around one of them and the table
//! beneath it; every hypothesis lies on that box, none on the other, which
//! without the region gets hypotheses too. A region with min above max is
//! refused, naming the key.

mod common;

use edgegrasp::detector::{Detector, DetectorConfig, Roi};
use edgegrasp::gripper::GripperModel;
use nalgebra::{Point3, Vector3};

#[test]
fn hypotheses_only_inside_the_region_of_interest() {
    let body = r#"<body pos="-.08 0 .02"><geom type="box" size=".02 .05 .02" rgba=".8 .2 .1 1"/></body>
<body pos=".08 0 .02"><geom type="box" size=".02 .05 .02" rgba=".1 .3 .8 1"/></body>"#;
    let cam = common::camera_looking_down([0.0, 0.0, 0.02], 0.55, 0.0);
    let view = common::render_xml(&common::world(640, 480, body, &cam.xml("cam")), "cam");
    let pose = view.frame.world_from_camera.unwrap();
    let on_box = |config: DetectorConfig| {
        let mut config = config;
        config.stages.gap = false;
        let d = Detector::new(config, GripperModel::franka_hand()).detect(&view.frame);
        let world: Vec<Point3<f64>> = d
            .candidates
            .iter()
            .map(|c| pose * Point3::from(Vector3::from(c.center)))
            .collect();
        let left = world.iter().filter(|p| p.x < 0.0).count();
        (left, world.len() - left)
    };
    assert!(matches!(on_box(DetectorConfig::default()), (l, r) if l > 0 && r > 0));
    // The left box and 6 cm of table round it, from the table to above the box, in the camera frame.
    let corners: Vec<Vector3<f64>> = [-0.16, 0.0]
        .iter()
        .flat_map(|&x| [-0.11, 0.11].map(|y| (x, y)))
        .flat_map(|(x, y)| [-0.01, 0.06].map(|z| Vector3::new(x, y, z)))
        .map(|p| (pose.inverse() * Point3::from(p)).coords)
        .collect();
    let lo = corners
        .iter()
        .fold(Vector3::repeat(f64::MAX), |a, c| a.inf(c));
    let hi = corners
        .iter()
        .fold(Vector3::repeat(f64::MIN), |a, c| a.sup(c));
    let roi = Roi {
        min: lo.into(),
        max: hi.into(),
    };
    let (left, right) = on_box(DetectorConfig {
        roi: Some(roi),
        ..Default::default()
    });
    assert!(
        left > 0 && right == 0,
        "{left} on the box inside, {right} outside"
    );
}

#[test]
fn a_region_with_min_above_max_is_refused() {
    let err = DetectorConfig::from_toml("roi = { min = [0.1, 0.0, 0.5], max = [0.0, 0.1, 0.7] }")
        .unwrap_err();
    assert!(err.contains("roi"), "{err}");
    assert!(
        DetectorConfig::from_toml("roi = { min = [0.0, 0.0, 0.5], max = [0.1, 0.1, 0.7] }").is_ok()
    );
}
