//! The square top face of a cube: PCA's in-plane axes are arbitrary there
//! (equal variances), yet the fingers must close parallel to a face. Every
//! top-down hypothesis and the top-ranked handle close within 5 degrees of a
//! face's normal, at several yaws.

mod common;

use nalgebra::{Rotation3, Vector3};

const HALF: f64 = 0.025;

fn check_cube(yaw_deg: f64) {
    let body = format!(
        r#"<body pos="0.01 0.0 {HALF}" euler="0 0 {yaw_deg}"><geom type="box" size="{HALF} {HALF} {HALF}" rgba=".2 .5 .8 1"/></body>"#
    );
    let cam = common::camera_looking_down([0.05, -0.03, HALF], 0.6, 0.0);
    let view = common::render_xml(&common::world(640, 480, &body, &cam.xml("cam")), "cam");
    let detection = edgegrasp::detector::Detector::new(
        edgegrasp::detector::DetectorConfig::default(),
        edgegrasp::gripper::GripperModel::franka_hand(),
    )
    .detect(&view.frame);
    let pose = view.frame.world_from_camera.unwrap();
    let yaw = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians());
    let off_face = |closing: [f64; 3]| {
        let a = pose.rotation * Vector3::from(closing);
        let best = (yaw * Vector3::x())
            .dot(&a)
            .abs()
            .max((yaw * Vector3::y()).dot(&a).abs());
        best.min(1.0).acos().to_degrees()
    };
    let top_down: Vec<_> = detection
        .candidates
        .iter()
        .filter(|c| (pose.rotation * Vector3::from(c.approach)).z < -0.9)
        .collect();
    assert!(
        !top_down.is_empty(),
        "yaw {yaw_deg}: no top-down hypothesis"
    );
    for c in &top_down {
        let angle = off_face(c.closing);
        assert!(
            angle < 5.0,
            "yaw {yaw_deg}: hypothesis {} closes {angle:.1} deg off the faces",
            c.id
        );
    }
    let top = detection
        .handles()
        .next()
        .unwrap_or_else(|| panic!("yaw {yaw_deg}: no valid handle"));
    assert!(off_face(top.closing) < 5.0);
}

#[test]
fn a_cube_top_face_closes_parallel_to_a_face() {
    for yaw in [0.0, 20.0, 37.0] {
        check_cube(yaw);
    }
}
