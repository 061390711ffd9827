//! The whole hand, at the grasp and on the way down. A small box whose
//! handle is clear locally (a free gap on both sides): with a tall box beside
//! it, where the 20 cm palm would be at the grasp, stage 1 rejects the hand
//! (the palm does not fit); with a plate above, in the palm's path from the
//! pre-grasp but clear of the hand at the grasp, the occlusion filter
//! (criterion 2) rejects it; with both away, the same handle is accepted.

mod common;

use nalgebra::{Point3, Vector3};

const SMALL: &str = r#"<body name="small" pos="0 0 .015"><geom type="box" size=".06 .02 .015" rgba=".8 .2 .1 1"/></body>"#;

/// The candidates on the small box's top face that close across its short
/// side, with `others` in the scene (the gap stage off when `gap` is false).
fn small_box_handles(others: &str, gap: bool) -> Vec<edgegrasp::detector::Candidate> {
    small_box_handles_seen_from(others, gap).0
}

/// [`small_box_handles`] and the camera's pose in the world.
fn small_box_handles_seen_from(
    others: &str,
    gap: bool,
) -> (
    Vec<edgegrasp::detector::Candidate>,
    nalgebra::Isometry3<f64>,
) {
    let cam = common::camera_looking_down([0.0, 0.02, 0.03], 0.6, 0.0);
    let view = common::render_xml(
        &common::world(640, 480, &format!("{SMALL}{others}"), &cam.xml("cam")),
        "cam",
    );
    let mut config = edgegrasp::detector::DetectorConfig::default();
    config.stages.gap = gap;
    let detection =
        edgegrasp::detector::Detector::new(config, edgegrasp::gripper::GripperModel::franka_hand())
            .detect(&view.frame);
    let world_from_camera = view.frame.world_from_camera.unwrap();
    let camera_from_world = world_from_camera.inverse();
    let top = (camera_from_world * Point3::new(0.0, 0.0, 0.03)).coords;
    let across = camera_from_world.rotation * Vector3::y();
    let found = detection
        .candidates
        .into_iter()
        .filter(|c| {
            (Vector3::from(c.center) - top).norm() < 0.05
                && Vector3::from(c.closing).dot(&across).abs() > 0.95
        })
        .collect();
    (found, world_from_camera)
}

/// A tall box beside the small one along its closing axis (+y), beyond the
/// fingers' gap but inside the palm's 20 cm width.
const TALL: &str = r#"<body name="tall" pos="0 .085 .09"><geom type="box" size=".08 .02 .09" rgba=".2 .6 .3 1"/></body>"#;
/// A plate 11 cm above the small box's top, off to +y: above the palm at the
/// grasp, in its path from the pre-grasp, and out of the camera's view of the box.
const PLATE: &str = r#"<body name="plate" pos="0 .085 .14"><geom type="box" size=".08 .02 .01" rgba=".2 .6 .3 1"/></body>"#;

#[test]
fn a_palm_that_does_not_fit_fails_stage_1() {
    assert!(
        small_box_handles(TALL, true).is_empty(),
        "a hand whose palm meets the tall box passed stage 1"
    );
    let found = small_box_handles(TALL, false);
    assert!(!found.is_empty(), "no hypothesis across the small box");
    for c in &found {
        let why = c.gap_finding.as_deref().unwrap_or("");
        assert!(why.contains("palm"), "{why}");
    }
}

#[test]
fn an_obstacle_in_the_palms_path_rejects_the_handle() {
    let near = small_box_handles(PLATE, true);
    assert!(!near.is_empty(), "no hypothesis across the small box");
    for c in &near {
        assert!(c.pass_gap, "the local gap is free");
        assert!(
            !c.pass_occlusion,
            "handle at {:?} should be occluded ({} points in path)",
            c.center, c.points_in_path
        );
        assert!(c.rank.is_none());
    }
    let far = small_box_handles("", true);
    assert!(!far.is_empty());
    assert!(
        far.iter().all(|c| c.pass_occlusion),
        "{:?}",
        far.iter().map(|c| c.points_in_path).collect::<Vec<_>>()
    );
    assert!(
        far.iter().any(|c| c.rank.is_some()),
        "with the tall box away the handle is valid"
    );
}

/// The bodies in `body` seen from 0.55 m above the 6 cm bar's top, 20 deg
/// off vertical, under Kinect noise seeds 1..=`seeds`: the camera pose and
/// the default detector's findings for each seed.
fn detections_under_noise(
    body: &str,
    seeds: u64,
) -> (
    nalgebra::Isometry3<f64>,
    Vec<(u64, edgegrasp::detector::Detection)>,
) {
    let cam = common::camera_looking_down([0.0, 0.0, 0.06], 0.55, 20.0);
    let view = common::render_xml(&common::world(640, 480, body, &cam.xml("cam")), "cam");
    let detector = edgegrasp::detector::Detector::new(
        edgegrasp::detector::DetectorConfig::default(),
        edgegrasp::gripper::GripperModel::franka_hand(),
    );
    let found = (1..=seeds)
        .map(|seed| {
            (
                seed,
                detector.detect(&common::kinect_noise(&view.frame, seed)),
            )
        })
        .collect();
    (view.frame.world_from_camera.unwrap(), found)
}

/// A bar standing on its long edge, taller than the fingers are long: the
/// fingers go in their full length l, so the palm comes down to the bar's
/// top (a gap margin above it, as stage 1 checks); the noise of that top is
/// not an obstacle in the palm's path, and the handle is valid.
#[test]
fn fingers_in_to_their_full_length_leave_the_palm_clear_of_the_top() {
    let body =
        r#"<body pos="0 0 .03"><geom type="box" size=".045 .015 .03" rgba=".8 .7 .5 1"/></body>"#;
    let hand = edgegrasp::gripper::GripperModel::franka_hand();
    for (seed, d) in detections_under_noise(body, 3).1 {
        let full = d
            .candidates
            .iter()
            .filter(|c| c.pass_parallel && (c.grasp_depth - hand.finger_length).abs() < 1e-3)
            .collect::<Vec<_>>();
        assert!(
            !full.is_empty(),
            "seed {seed}: no full-length hypothesis across the bar"
        );
        for c in full {
            assert!(
                c.pass_occlusion,
                "seed {seed}: hypothesis {}: {:?}",
                c.id, c.rejected
            );
        }
    }
}

/// A block beside the small box, beyond the fingers but under the 20 cm palm,
/// its top 2.7 cm above the small box's: no accepted handle puts the palm's
/// face, where the trial takes it, below that top (a stage that checked the
/// palm from a gap margin above its face let the 2.6 cm-deep grasp through,
/// its palm 1 mm into the block); a shallower grasp clears it and is valid.
#[test]
fn the_palm_is_checked_from_its_face_down_to_a_neighbour_just_below_it() {
    let neighbour_top = 0.057;
    let block = format!(
        r#"<body name="block" pos="0 .075 {z}"><geom type="box" size=".03 .02 {z}" rgba=".2 .6 .3 1"/></body>"#,
        z = neighbour_top / 2.0
    );
    let (found, world_from_camera) = small_box_handles_seen_from(&block, true);
    let valid: Vec<_> = found.iter().filter(|c| c.rank.is_some()).collect();
    assert!(!valid.is_empty(), "no valid handle across the small box");
    for c in valid {
        assert_palm_clears(c, &world_from_camera, neighbour_top, "");
    }
}

/// The palm's face, where the trial takes it for handle `c`, stands above
/// height `z` (world).
fn assert_palm_clears(
    c: &edgegrasp::detector::Candidate,
    world_from_camera: &nalgebra::Isometry3<f64>,
    z: f64,
    context: &str,
) {
    let hand = edgegrasp::gripper::GripperModel::franka_hand();
    let grasp = edgegrasp::eval::grasp::grasp_from_handle(c, world_from_camera, &hand);
    let palm_face = grasp.tip[2] - grasp.approach[2] * hand.finger_length;
    assert!(
        palm_face > z,
        "{context}handle {} ({} m deep): the palm's face at z = {palm_face:.4} is below the block's top {z}",
        c.id,
        c.grasp_depth
    );
}

/// The same bar with a block beside it, beyond the fingers but under the
/// palm, 7 mm taller than the bar: within a gap margin of the handle's top
/// (the highest noisy point of the finger strip, a few mm above the bar's),
/// so a palm test that exempted everything that low let a full-length grasp
/// through, its palm's face meeting the block. Only the bar's own top, in
/// the fingers' strip, is exempt; the grasp goes shallower and clears it.
#[test]
fn a_neighbour_as_high_as_the_top_blocks_a_full_length_grasp() {
    let neighbour_top = 0.067;
    let body = format!(
        r#"<body pos="0 0 .03"><geom type="box" size=".045 .015 .03" rgba=".8 .7 .5 1"/></body>
        <body pos="0 .08 {z}"><geom type="box" size=".04 .02 {z}" rgba=".2 .6 .3 1"/></body>"#,
        z = neighbour_top / 2.0
    );
    let (world_from_camera, found) = detections_under_noise(&body, 4);
    let camera_from_world = world_from_camera.inverse();
    let bar_top = (camera_from_world * Point3::new(0.0, 0.0, 0.06)).coords;
    let across = camera_from_world.rotation * Vector3::y();
    for (seed, d) in found {
        let valid: Vec<_> = d
            .candidates
            .iter()
            .filter(|c| {
                c.rank.is_some()
                    && (Vector3::from(c.center) - bar_top).norm() < 0.05
                    && Vector3::from(c.closing).dot(&across).abs() > 0.95
            })
            .collect();
        assert!(
            !valid.is_empty(),
            "seed {seed}: no valid handle across the bar"
        );
        for c in valid {
            assert_palm_clears(
                c,
                &world_from_camera,
                neighbour_top,
                &format!("seed {seed}: "),
            );
        }
    }
}

/// A bar whose top steps up 6.5 mm beside the fingers (a box lying on it):
/// between the fingers along the closing axis, but beyond their width along
/// f, under the palm, and within a gap margin of the handle's top (the
/// highest noisy point of the strip). A palm test that exempted everything
/// between the fingers that low let a full-length grasp through beside the
/// step, its palm's face meeting it (as in `clutter_pile`'s palm collisions
/// with the target); only the fingers' own strip is exempt.
#[test]
fn a_step_in_the_top_beside_the_fingers_blocks_the_palm() {
    let step_top = 0.0665;
    let body = format!(
        r#"<body pos="0 0 .03"><geom type="box" size=".045 .015 .03" rgba=".8 .7 .5 1"/></body>
        <body pos=".03 0 {z}"><geom type="box" size=".015 .015 {h}" rgba=".8 .7 .5 1"/></body>"#,
        z = (0.06 + step_top) / 2.0,
        h = (step_top - 0.06) / 2.0
    );
    let (world_from_camera, found) = detections_under_noise(&body, 4);
    let across = world_from_camera.inverse().rotation * Vector3::y();
    let hand = edgegrasp::gripper::GripperModel::franka_hand();
    let mut checked = 0;
    for (seed, d) in found {
        for c in d
            .candidates
            .iter()
            .filter(|c| c.rank.is_some() && Vector3::from(c.closing).dot(&across).abs() > 0.95)
        {
            let grasp = edgegrasp::eval::grasp::grasp_from_handle(c, &world_from_camera, &hand);
            // Handles whose palm (63 mm along the bar) reaches over the step
            // but whose fingers do not close on it.
            let x = grasp.tip[0];
            if x < 0.015 - hand.finger_width / 2.0 && x > 0.015 - hand.palm_depth / 2.0 {
                assert_palm_clears(c, &world_from_camera, step_top, &format!("seed {seed}: "));
                checked += 1;
            }
        }
    }
    assert!(checked > 0, "no valid handle beside the step to check");
}
