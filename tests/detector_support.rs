//! The support is a solid (issue: "handles on objects, reachable by the
//! whole hand, deep enough to hold"). A box near the edge of a table: no
//! hypothesis lies on the table, and no finger or palm of any hypothesis that
//! passes stage 1 enters the table's half-space. A lying cylinder: the
//! accepted handle's fingertips reach below its axis; a hand whose fingers
//! are too short to get there is rejected by stage 1. A box in a bin: no
//! hypothesis lies on the bin's walls or rims.

mod common;

use edgegrasp::detector::handle::LocalBox;
use edgegrasp::detector::{Detector, DetectorConfig};
use edgegrasp::gripper::GripperModel;
use nalgebra::{Point3, Vector3};

const TABLE_TOP: f64 = 0.10;

/// A 50 cm table 10 cm above the ground, its edge in view, and a box 3 cm from the edge.
fn table_and_box() -> String {
    format!(
        r#"<body pos="0 0 {z}"><geom type="box" size=".25 .25 .02" rgba=".55 .45 .35 1"/></body>
<body pos=".20 0 {b}"><geom type="box" size=".02 .06 .02" rgba=".2 .3 .8 1"/></body>"#,
        z = TABLE_TOP - 0.02,
        b = TABLE_TOP + 0.02
    )
}

#[test]
fn no_hypothesis_on_the_table_and_no_hand_inside_it() {
    let cam = common::camera_looking_down([0.12, 0.0, TABLE_TOP], 0.5, 20.0);
    let view = common::render_xml(
        &common::world(640, 480, &table_and_box(), &cam.xml("cam")),
        "cam",
    );
    let mut config = DetectorConfig::default();
    config.stages.gap = false; // every hypothesis, whatever stage 1 says
    let hand = GripperModel::franka_hand();
    let detector = Detector::new(config, hand.clone());
    let d = detector.detect(&view.frame);
    let pose = view.frame.world_from_camera.unwrap();
    let support = d.support.expect("the table top is the dominant plane");
    let up = pose.rotation * support.normal;
    let on_table = pose.inverse() * Point3::new(0.0, 0.0, TABLE_TOP);
    assert!(
        up.z > 0.999 && support.height(&on_table.coords).abs() < 0.003,
        "the support {support:?} is not the table top"
    );
    assert!(!d.candidates.is_empty(), "no hypothesis on the box");
    for c in &d.candidates {
        let world = pose * Point3::from(Vector3::from(c.center));
        assert!(
            world.z > TABLE_TOP + 0.01,
            "hypothesis {} on the table: centre at z = {:.3}",
            c.id,
            world.z
        );
        if c.gap_finding.is_some() {
            continue; // stage 1 rejects it
        }
        // The fingers at the grasp depth and the palm above them.
        let h = &d.hypotheses[c.id];
        let (t, l, half_w) = (
            hand.finger_thickness,
            hand.finger_length,
            hand.finger_width / 2.0,
        );
        let inner = h.width / 2.0;
        let bottom = h.top - h.grasp_depth;
        let palm_bottom = bottom + l;
        let boxes = [
            LocalBox::new((inner, inner + t), (-half_w, half_w), (bottom, h.top + l)),
            LocalBox::new((-inner - t, -inner), (-half_w, half_w), (bottom, h.top + l)),
            LocalBox::new(
                (-hand.palm_width / 2.0, hand.palm_width / 2.0),
                (-hand.palm_depth / 2.0, hand.palm_depth / 2.0),
                (palm_bottom, palm_bottom + hand.palm_height),
            ),
        ];
        for b in boxes {
            for corner in b.corners() {
                let z = (pose * Point3::from(h.frame.to_camera(corner))).z;
                assert!(
                    z >= TABLE_TOP - 1e-3,
                    "hypothesis {}: the hand reaches z = {z:.4}, inside the table",
                    c.id
                );
            }
        }
    }
    // With stage 1 on, the box still gets a valid handle.
    let on = Detector::new(DetectorConfig::default(), hand).detect(&view.frame);
    assert!(on.handles().next().is_some(), "no valid handle on the box");
}

const RADIUS: f64 = 0.025;

fn lying_cylinder() -> String {
    format!(
        r#"<body pos="0 0 {RADIUS}" euler="0 90 20"><geom type="cylinder" size="{RADIUS} .06" rgba=".9 .8 .2 1"/></body>"#
    )
}

#[test]
fn fingers_reach_below_a_lying_cylinders_axis_or_stage_1_rejects_the_hand() {
    let cam = common::camera_looking_down([0.0, 0.0, RADIUS], 0.55, 30.0);
    let view = common::render_xml(
        &common::world(640, 480, &lying_cylinder(), &cam.xml("cam")),
        "cam",
    );
    let pose = view.frame.world_from_camera.unwrap();
    let hand = GripperModel::franka_hand();
    let d = Detector::new(DetectorConfig::default(), hand.clone()).detect(&view.frame);
    let top = d
        .handles()
        .next()
        .expect("a valid handle across the cylinder");
    let tip_z = edgegrasp::eval::grasp::grasp_from_handle(top, &pose, &hand).tip[2];
    assert!(
        tip_z < RADIUS,
        "fingertips stop at z = {tip_z:.3}, above the axis at {RADIUS}"
    );
    // Fingers 1.5 cm long cannot reach below the axis from the top (2.5 cm):
    // no hand of that kind passes stage 1.
    let short = GripperModel {
        finger_length: 0.015,
        ..hand
    };
    let d = Detector::new(DetectorConfig::default(), short).detect(&view.frame);
    assert!(
        d.candidates.iter().all(|c| !c.pass_gap),
        "a short-fingered hand passed stage 1 on the cylinder"
    );
}

/// Unseen space is not free: a tall box seen obliquely hides the space
/// behind it, so a hand closing towards the camera would put its far finger
/// where nothing was observed (with the test switched off,
/// `max_unseen_fraction = 1`, such a finger is more than a quarter unseen);
/// stage 1 rejects every such hand but those whose far finger stands beyond
/// the shadow's bulk (and so beyond the box), and no hand that passes stage 1
/// has a finger more than `max_unseen_fraction` unseen.
#[test]
fn a_finger_in_unseen_space_fails_stage_1() {
    let body =
        r#"<body pos="0 0 .04"><geom type="box" size=".06 .02 .04" rgba=".2 .6 .3 1"/></body>"#;
    let cam = common::camera_looking_down([0.0, 0.0, 0.08], 0.5, 40.0);
    let view = common::render_xml(&common::world(640, 480, body, &cam.xml("cam")), "cam");
    let pose = view.frame.world_from_camera.unwrap();
    let along_y = |config: DetectorConfig| {
        let mut config = config;
        config.stages.gap = false;
        let d = Detector::new(config, GripperModel::franka_hand()).detect(&view.frame);
        d.candidates
            .iter()
            .filter(|c| {
                let top = (pose * Point3::from(Vector3::from(c.center))).z > 0.075;
                let along_y = (pose.rotation * Vector3::from(c.closing)).y.abs() > 0.95;
                top && along_y
            })
            .map(|c| {
                // Where the two fingers' inner faces stand, along world y.
                let y = (pose * Point3::from(Vector3::from(c.center))).y;
                let span = (y - c.width / 2.0, y + c.width / 2.0);
                (c.gap_finding.clone(), d.hypotheses[c.id].unseen, span)
            })
            .collect::<Vec<_>>()
    };
    let seen = along_y(DetectorConfig::default());
    assert!(!seen.is_empty(), "no hypothesis across the box's top");
    for (why, _, span) in &seen {
        // A hand passes only with its far finger beyond the shadow's bulk,
        // which here lies past the box's true back face (y = 0.02); one whose
        // finger stands in the shadow fails for what the camera cannot see.
        let straddles = span.0 <= -0.02 + 1e-3 && span.1 >= 0.02 - 1e-3;
        match why {
            None => assert!(
                straddles,
                "a passing hand's fingers at {span:?} stand inside the box"
            ),
            Some(why) if !straddles => assert!(
                why.contains("unseen") || why.contains("out of view"),
                "fingers at {span:?}: {why}"
            ),
            Some(_) => {}
        }
    }
    let blind = along_y(DetectorConfig {
        max_unseen_fraction: 1.0,
        ..Default::default()
    });
    assert!(
        blind.iter().any(|(_, u, _)| u.iter().any(|&f| f > 0.25)),
        "{blind:?}"
    );
    let d =
        Detector::new(DetectorConfig::default(), GripperModel::franka_hand()).detect(&view.frame);
    for c in d.candidates.iter().filter(|c| c.pass_gap) {
        let u = d.hypotheses[c.id].unseen;
        assert!(
            u.iter().all(|&f| f <= 0.25),
            "hypothesis {}: {u:?} unseen",
            c.id
        );
    }
}

/// Walls 2 cm thick and `BIN[2]` tall around `BIN[0]` x `BIN[1]` (inner half-sizes).
const BIN: [f64; 3] = [0.2, 0.15, 0.08];

fn bin_walls() -> String {
    let (hx, hy, t, height) = (BIN[0], BIN[1], 0.01, BIN[2]);
    let mut bodies = String::new();
    for (x, y, sx, sy) in [
        (0.0, hy + t, hx + 2.0 * t, t),
        (0.0, -hy - t, hx + 2.0 * t, t),
        (hx + t, 0.0, t, hy),
        (-hx - t, 0.0, t, hy),
    ] {
        bodies += &format!(
            r#"<geom type="box" pos="{x} {y} {z}" size="{sx} {sy} {z}" rgba=".5 .4 .3 1"/>"#,
            z = height / 2.0
        );
    }
    bodies
}

/// A bin 40 x 30 cm inside, walls 2 cm thick and 8 cm tall, on the ground,
/// with a box in it; seen from 0.7 m, a little tilted, as the pile suite's
/// bin scenes are. The box closes across the tilt, so that neither finger
/// goes down in its shadow (unseen space, which stage 1 refuses).
#[test]
fn no_hypothesis_on_a_bins_walls() {
    let (hx, hy) = (BIN[0], BIN[1]);
    let mut bodies = bin_walls();
    bodies += r#"<body pos=".05 .02 .02" euler="0 0 100"><geom type="box" size=".06 .025 .02" rgba=".2 .3 .8 1"/></body>"#;
    let cam = common::camera_looking_down([0.0, 0.0, 0.0], 0.7, 15.0);
    let view = common::render_xml(&common::world(640, 480, &bodies, &cam.xml("cam")), "cam");
    let pose = view.frame.world_from_camera.unwrap();
    let mut config = DetectorConfig::default();
    config.stages.gap = false; // every hypothesis, whatever stage 1 says
    let d = Detector::new(config, GripperModel::franka_hand()).detect(&view.frame);
    assert!(!d.candidates.is_empty(), "no hypothesis on the box");
    for c in &d.candidates {
        let p = pose * Point3::from(Vector3::from(c.center));
        let in_wall = p.x.abs() > hx - 0.005 || p.y.abs() > hy - 0.005;
        assert!(
            !in_wall,
            "hypothesis {} on the bin at ({:.3}, {:.3}, {:.3})",
            c.id, p.x, p.y, p.z
        );
    }
    let on =
        Detector::new(DetectorConfig::default(), GripperModel::franka_hand()).detect(&view.frame);
    assert!(on.handles().next().is_some(), "no valid handle on the box");
}

/// A piece broken off a wall's rim is structure too: a post as tall as the
/// bin, 3 mm inside a wall, has its top on the rim's plane beside the rim,
/// so it gets no hypotheses; the same post 6 cm from the wall is an object
/// and gets them.
#[test]
fn a_piece_beside_a_bins_rim_is_structure_a_piece_apart_is_not() {
    let hypotheses_on_post = |gap: f64| {
        let y = BIN[1] - 0.01 - gap;
        let post = format!(
            r#"<body pos="0 {y} {z}"><geom type="box" size=".03 .01 {z}" rgba=".5 .4 .3 1"/></body>"#,
            z = BIN[2] / 2.0
        );
        let cam = common::camera_looking_down([0.0, 0.0, 0.0], 0.7, 0.0);
        let bodies = bin_walls() + &post;
        let view = common::render_xml(&common::world(640, 480, &bodies, &cam.xml("cam")), "cam");
        let pose = view.frame.world_from_camera.unwrap();
        let mut config = DetectorConfig::default();
        config.stages.gap = false;
        let d = Detector::new(config, GripperModel::franka_hand()).detect(&view.frame);
        d.candidates
            .iter()
            .filter(|c| {
                let p = pose * Point3::from(Vector3::from(c.center));
                p.x.abs() < 0.03 && (p.y - y).abs() < 0.011 && p.z > BIN[2] - 0.01
            })
            .count()
    };
    assert_eq!(
        hypotheses_on_post(0.003),
        0,
        "the post beside the rim got hypotheses"
    );
    assert!(
        hypotheses_on_post(0.06) > 0,
        "the post apart from the wall got none"
    );
}

/// A support plane camera.json names (a calibrated table) is the support:
/// given scaled and with its sign flipped, the detector uses it normalised
/// and facing the camera, and the box on it still gets a valid handle. One
/// through the camera, or with no normal, is refused naming the key.
#[test]
fn a_named_support_plane_is_the_support() {
    let cam = common::camera_looking_down([0.12, 0.0, TABLE_TOP], 0.5, 20.0);
    let mut view = common::render_xml(
        &common::world(640, 480, &table_and_box(), &cam.xml("cam")),
        "cam",
    );
    let pose = view.frame.world_from_camera.unwrap();
    // The table top in the camera frame: n . p + d = 0, n towards the camera.
    let n = pose.inverse().rotation * Vector3::z();
    let on = (pose.inverse() * Point3::new(0.0, 0.0, TABLE_TOP)).coords;
    let d = -n.dot(&on);
    let given = [-3.0 * n.x, -3.0 * n.y, -3.0 * n.z, -3.0 * d];
    view.frame.support_plane = edgegrasp::sensor::read::support_plane(given);
    let det =
        Detector::new(DetectorConfig::default(), GripperModel::franka_hand()).detect(&view.frame);
    let s = det.support.expect("the named support");
    assert!(
        (s.normal - n).norm() < 1e-9 && (s.offset - d).abs() < 1e-9,
        "{s:?}"
    );
    assert!(s.inlier_fraction > 0.2, "{s:?}");
    assert!(det.handles().next().is_some(), "no valid handle on the box");

    let path = std::path::Path::new("camera.json");
    let json = |plane: &str| {
        format!(
            r#"{{"fx": 525, "fy": 525, "cx": 319.5, "cy": 239.5, "width": 640, "height": 480, "support_plane": {plane}}}"#
        )
    };
    for bad in ["[0, 0, 0, 1]", "[0, 0, 1, 0]", "[0, 1]"] {
        let err = edgegrasp::sensor::read::camera_from_json(path, &json(bad)).unwrap_err();
        assert!(err.to_string().contains("support_plane"), "{bad}: {err}");
    }
    let ok = edgegrasp::sensor::read::camera_from_json(path, &json("[0, 0, -2, 1.2]")).unwrap();
    assert_eq!(ok.support_plane, Some([0.0, 0.0, -2.0, 1.2]));
}
