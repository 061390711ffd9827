//! A box lying on a table, rendered: the top-ranked handle closes across the
//! box's short side (within 5 degrees), is centred on the top face (within
//! 1 cm), and its two boundary lines lie on the box's two long edges (within
//! 2 px) and are parallel; also when its segment is eroded by 1 cm. On a
//! noisy sensor its fingers still reach down to the table.

mod common;

use nalgebra::{Rotation3, Vector3};

const HALF: [f64; 3] = [0.08, 0.025, 0.015];
const CENTER: [f64; 3] = [0.02, 0.01, 0.015];
const YAW_DEG: f64 = 25.0;

#[test]
fn top_handle_grips_the_box_across_its_short_side() {
    check_top_handle(edgegrasp::detector::DetectorConfig::default(), 0.0);
}

/// With the normals blurred over 2 cm (and across depth jumps) and no crease
/// take-back, region growing stops at least 1 cm inside the top face's long
/// edges; the boundary lines come from the object's silhouette, so they still
/// lie on the true edges.
#[test]
fn an_eroded_segment_still_gets_its_lines_on_the_true_edges() {
    let config = edgegrasp::detector::DetectorConfig {
        normal_radius: 0.02,
        normal_max_radius_px: 20,
        plane_tolerance: 0.0,
        discontinuity_ratio: 0.2,
        ..Default::default()
    };
    check_top_handle(config, 0.01);
}

/// Kinect v1 noise on the box's sides cannot stop the fingers short: the
/// top handle's fingers go down beside the whole side, to the table less
/// the support clearance (3 mm), over several noise draws. The deepest
/// grasp holds best: fingertips a few millimetres down a box slip. (The box
/// closes across the camera's tilt, so neither finger is in the box's
/// shadow, which stage 1 rightly treats as unseen.)
#[test]
fn on_a_noisy_sensor_the_fingers_reach_down_to_the_table() {
    let body = format!(
        r#"<body pos="{} {} {}" euler="0 0 {yaw}"><geom type="box" size="{} {} {}" rgba=".8 .15 .1 1"/></body>"#,
        CENTER[0],
        CENTER[1],
        CENTER[2],
        HALF[0],
        HALF[1],
        HALF[2],
        yaw = 90.0
    );
    let cam = common::camera_looking_down([CENTER[0], CENTER[1], CENTER[2]], 0.6, 25.0);
    let view = common::render_xml(&common::world(640, 480, &body, &cam.xml("cam")), "cam");
    let height = 2.0 * HALF[2];
    for seed in 1..=4 {
        let frame = common::kinect_noise(&view.frame, seed);
        let detection = edgegrasp::detector::Detector::new(
            edgegrasp::detector::DetectorConfig::default(),
            edgegrasp::gripper::GripperModel::franka_hand(),
        )
        .detect(&frame);
        let top = detection
            .handles()
            .next()
            .unwrap_or_else(|| panic!("seed {seed}: no valid handle"));
        assert!(
            top.grasp_depth > height - 0.008 && top.grasp_depth < height + 0.003,
            "seed {seed}: grasp depth {:.1} mm on a {:.1} mm tall box",
            top.grasp_depth * 1e3,
            height * 1e3
        );
    }
}

/// The box's top handle under `config`, whose top-face segment must stop at
/// least `erosion` (m) inside the face's long edges.
fn check_top_handle(config: edgegrasp::detector::DetectorConfig, erosion: f64) {
    let body = format!(
        r#"<body pos="{} {} {}" euler="0 0 {YAW_DEG}"><geom type="box" size="{} {} {}" rgba=".8 .15 .1 1"/></body>"#,
        CENTER[0], CENTER[1], CENTER[2], HALF[0], HALF[1], HALF[2]
    );
    // Straight down from 0.6 m, the box off the image centre: the top face is
    // parallel to the image, so c_z cannot tell its centres apart.
    let cam =
        common::camera_looking_down([CENTER[0] + 0.06, CENTER[1] - 0.04, CENTER[2]], 0.6, 0.0);
    let view = common::render_xml(&common::world(640, 480, &body, &cam.xml("cam")), "cam");
    let detection =
        edgegrasp::detector::Detector::new(config, edgegrasp::gripper::GripperModel::franka_hand())
            .detect(&view.frame);
    let top = detection
        .handles()
        .next()
        .expect("at least one valid handle");
    let pose = view.frame.world_from_camera.unwrap();
    let yaw = Rotation3::from_axis_angle(&Vector3::z_axis(), YAW_DEG.to_radians());

    let closing = pose.rotation * Vector3::from(top.closing);
    let short_side = yaw * Vector3::y();
    let angle = closing.dot(&short_side).abs().min(1.0).acos().to_degrees();
    assert!(
        angle < 5.0,
        "closing axis {angle:.1} deg off the short side"
    );

    let centre = pose * nalgebra::Point3::from(Vector3::from(top.center));
    let face = Vector3::new(CENTER[0], CENTER[1], 2.0 * HALF[2]);
    let off = (centre.coords - face).norm();
    assert!(
        off < 0.01,
        "centre {:.1} mm from the top face's centre",
        off * 1e3
    );

    // r: half the box's short side, from the silhouette contacts.
    assert!(
        (top.radius - HALF[1]).abs() < 0.003,
        "handle radius {:.1} mm, the box's half-width is {:.1} mm",
        top.radius * 1e3,
        HALF[1] * 1e3
    );
    let seg = &detection.segmentation.segments[top.segment as usize];
    let across = seg.minor_extent.1 - seg.minor_extent.0;
    assert!(
        across <= 2.0 * (HALF[1] - erosion) + 1e-3,
        "the segment spans {:.1} mm across a {:.1} mm face: not eroded by {:.1} mm",
        across * 1e3,
        2e3 * HALF[1],
        erosion * 1e3
    );
    let [plus, minus] = top.lines.expect("both boundary lines");
    let edge = |sign: f64| {
        let a = yaw * Vector3::new(-HALF[0], sign * HALF[1], 2.0 * HALF[2])
            + Vector3::new(CENTER[0], CENTER[1], 0.0);
        let b = yaw * Vector3::new(HALF[0], sign * HALF[1], 2.0 * HALF[2])
            + Vector3::new(CENTER[0], CENTER[1], 0.0);
        (cam.project(a), cam.project(b))
    };
    let edges = [edge(1.0), edge(-1.0)];
    let on_edge = |line: &edgegrasp::geometry::line::Line2| -> Option<usize> {
        (0..2).find(|&e| {
            [line.start, line.end]
                .iter()
                .all(|&p| common::distance_to_line(p, edges[e].0, edges[e].1) <= 2.0)
        })
    };
    let (ep, em) = (on_edge(&plus), on_edge(&minus));
    assert!(
        ep.is_some() && em.is_some() && ep != em,
        "lines {plus:?} / {minus:?} are not on the two long edges {edges:?}"
    );
    let parallel = plus
        .direction()
        .dot(&minus.direction())
        .abs()
        .min(1.0)
        .acos()
        .to_degrees();
    assert!(parallel < 3.0, "boundary lines {parallel:.1} deg apart");
    assert!(top.features.unwrap().a_b < 1e-2);
}
