//! The paper's Fig. "erroneous axis" cases. (a) On a box, a closing axis that
//! cuts across a corner meets a long edge on one side and the corner on the
//! other: the boundary lines are not parallel and the parallel test rejects
//! the handle, while the axis across the short side passes. (b) On a lying
//! cylinder the lines are its two parallel silhouette edges for any axis, but
//! an axis not perpendicular to them gets a large a_axis, a higher cost, and
//! is rejected by stage 2's axis test (Fig. 3b).

mod common;

use edgegrasp::detector::cost;
use nalgebra::{Point3, Vector3};

fn camera_frame(view: &edgegrasp::sim::CameraView, world: Vector3<f64>) -> Vector3<f64> {
    (view.frame.world_from_camera.unwrap().inverse() * Point3::from(world)).coords
}

fn rotate_about(axis: Vector3<f64>, v: Vector3<f64>, deg: f64) -> Vector3<f64> {
    nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), deg.to_radians()) * v
}

#[test]
fn axis_across_a_box_corner_is_rejected_by_the_parallel_test() {
    let body =
        r#"<body pos="0 0 .015"><geom type="box" size=".05 .025 .015" rgba=".2 .4 .8 1"/></body>"#;
    let cam = common::camera_looking_down([0.0, 0.0, 0.03], 0.5, 0.0);
    let view = common::render_xml(&common::world(640, 480, body, &cam.xml("cam")), "cam");
    let st = common::stages(&view.frame);
    let seg = st.segment_near(camera_frame(&view, Vector3::new(0.0, 0.0, 0.03)));
    let short_side = camera_frame(&view, Vector3::y()) - camera_frame(&view, Vector3::zeros());
    let long_side = camera_frame(&view, Vector3::x()) - camera_frame(&view, Vector3::zeros());
    // Centred 3 cm towards one end, the closing axis turned 40 degrees: along
    // +a it runs into the corner, along -a into a long edge.
    let offset = long_side * 0.03;
    let lines = |deg: f64| {
        let closing = rotate_about(seg.normal, short_side, deg);
        st.hypothesis_and_lines(seg, closing, offset).1
    };
    let skew = lines(40.0);
    let angle = skew.angle_deg.expect("both sides have a line");
    assert!(
        angle > st.config.parallel_max_deg,
        "lines only {angle:.1} deg apart"
    );
    assert!(!skew.pass_parallel);
    let square = lines(0.0);
    assert!(
        square.pass_parallel,
        "the axis across the short side must pass: {:?}",
        square.reason
    );
    assert!(square.angle_deg.unwrap() < 3.0);
}

#[test]
fn axis_oblique_to_a_cylinder_ranks_below_the_perpendicular_one() {
    let body = r#"<body pos="0 0 .025" euler="0 90 0"><geom type="cylinder" size=".025 .06" rgba=".8 .6 .1 1"/></body>"#;
    let cam = common::camera_looking_down([0.0, 0.0, 0.05], 0.5, 0.0);
    let view = common::render_xml(&common::world(640, 480, body, &cam.xml("cam")), "cam");
    let st = common::stages(&view.frame);
    let seg = st.segment_near(camera_frame(&view, Vector3::new(0.0, 0.0, 0.045)));
    let across = camera_frame(&view, Vector3::y()) - camera_frame(&view, Vector3::zeros());
    let features = |deg: f64| {
        let closing = rotate_about(seg.normal, across, deg);
        let (h, l) = st.hypothesis_and_lines(seg, closing, Vector3::zeros());
        let (plus, minus) = l.lines().expect("both silhouette lines");
        let (a_b, a_axis) = cost::line_features(
            &plus,
            &minus,
            h.frame.closing_in_image(&st.cloud.intrinsics),
        );
        let f = cost::Features {
            a_b,
            a_axis,
            c_z: h.frame.center.z,
            c_z_norm: 0.0,
        };
        (l, f, cost::cost(&f, &st.config))
    };
    let (perp_lines, perp, perp_cost) = features(0.0);
    let (skew_lines, skew, skew_cost) = features(30.0);
    // Both pairs of lines are the parallel silhouette edges ...
    assert!(perp_lines.angle_deg.unwrap() < 3.0 && skew_lines.angle_deg.unwrap() < 3.0);
    // ... and the Fig. 3b test keeps the perpendicular axis and rejects the
    // one 30 degrees off the lines' normal.
    assert!(perp_lines.pass_parallel, "{:?}", perp_lines.reason);
    assert!(
        !skew_lines.pass_parallel
            && skew_lines
                .reason
                .as_deref()
                .is_some_and(|r| r.contains("closing axis")),
        "{:?}",
        skew_lines.reason
    );
    // Measured within 8 degrees: the fingers reach past the equator, so the
    // silhouette spans heights the camera sees with some parallax.
    assert!(
        (skew_lines.axis_deg.unwrap() - 30.0).abs() < 8.0,
        "{:?}",
        skew_lines.axis_deg
    );
    assert!(
        perp.a_b < 0.01 && skew.a_b < 0.01,
        "a_b {} / {}",
        perp.a_b,
        skew.a_b
    );
    // ... but only one axis is normal to them: |a . u| = sin 30 for the other.
    assert!(
        perp.a_axis < 0.05,
        "perpendicular axis: a_axis {}",
        perp.a_axis
    );
    // sin 30 = 0.5; within the 8 degrees above: sin 22 .. sin 38.
    assert!(
        (0.37..0.62).contains(&skew.a_axis),
        "30 degree axis: a_axis {}",
        skew.a_axis
    );
    assert!(
        skew_cost > perp_cost + 0.1,
        "costs {skew_cost} vs {perp_cost}"
    );
}
