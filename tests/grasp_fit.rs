//! Where the hand goes is where the detector checked it fits. An object
//! nearly as wide as the hand's opening d is taken with the hand opened to d
//! (the detector only asks `opening_clearance` each side of the span, and a
//! larger clearance refuses it), and it comes up. On a lying cylinder the
//! handle's centre c lies below the handle's top (c is on the mean of the
//! curved surface): the fingertips are placed from the top, so the palm of a
//! full-length grasp stays above the cylinder, while the fingertips still
//! reach below its axis.

mod common;

use edgegrasp::detector::{Candidate, Detector, DetectorConfig};
use edgegrasp::eval::grasp::grasp_from_handle;
use edgegrasp::eval::label::label;
use edgegrasp::geometry::collision::Primitive;
use edgegrasp::scene::Scene;
use edgegrasp::sim::mujoco::{Data, Model};
use edgegrasp::sim::trial::{Grasp, Outcome, TrialConfig, run_trial};
use nalgebra::Vector3;

/// The scene's frame, its valid handles under `config`, and each one's grasp.
fn handles(scene: &Scene, config: DetectorConfig) -> Vec<(Candidate, Grasp)> {
    let view = scene.render().unwrap();
    let pose = view.clean.frame.world_from_camera.unwrap();
    let detection = Detector::new(config, scene.gripper.clone()).detect(&view.noisy);
    detection
        .handles()
        .map(|c| (c.clone(), grasp_from_handle(c, &pose, &scene.gripper)))
        .collect()
}

/// The closing axis within 10 deg of the world's y axis.
fn closes_along_y(g: &Grasp) -> bool {
    Vector3::from(g.closing).y.abs() > 10f64.to_radians().cos()
}

#[test]
fn a_box_nearly_as_wide_as_the_opening_is_taken_with_the_hand_open_to_d() {
    // 7.5 cm across y, 12 cm along x, 4 cm tall; the Franka hand opens 8 cm.
    let scene = common::scene_with(vec![(
        common::cuboid([0.06, 0.0375, 0.02], 0.1, common::RED),
        [0.0, 0.0],
    )]);
    let d = scene.gripper.max_opening;
    let across: Vec<(Candidate, Grasp)> = handles(&scene, DetectorConfig::default())
        .into_iter()
        .filter(|(_, g)| closes_along_y(g))
        .collect();
    let (top, grasp) = across.first().expect("a handle across the 7.5 cm side");
    assert!(
        top.width + 2.0 * DetectorConfig::default().opening_clearance <= d + 1e-12,
        "span {} does not fit d = {d}",
        top.width
    );
    assert!(
        (grasp.opening - d).abs() < 1e-12,
        "the hand opens to {} for a 7.5 cm span, not to d",
        grasp.opening
    );
    let l = label(&scene, grasp, 0.5);
    assert!(l.label, "{l:?}");
    let model = Model::from_xml_str(&scene.mjcf()).unwrap();
    let mut data = Data::new(&model).unwrap();
    let trial = run_trial(
        &mut data,
        &scene.gripper,
        grasp,
        "obj_0",
        &TrialConfig::default(),
    )
    .unwrap();
    assert_eq!(trial.outcome, Outcome::Success, "{trial:?}");

    // Asking 4 mm each side leaves 7.2 cm: no handle across the 7.5 cm side.
    let strict = DetectorConfig {
        opening_clearance: 0.004,
        ..DetectorConfig::default()
    };
    assert!(
        handles(&scene, strict)
            .iter()
            .all(|(_, g)| !closes_along_y(g)),
        "a 7.5 cm span passed with 4 mm clearance in an 8 cm opening"
    );
}

#[test]
fn a_lying_cylinders_palm_stays_above_it_and_the_fingers_reach_below_its_axis() {
    const RADIUS: f64 = 0.03;
    let mut def = common::block(
        "cylinder",
        Primitive::Cylinder {
            radius: RADIUS,
            half_height: 0.06,
        },
        0.15,
        common::BLUE,
    );
    // Lying along x: the cylinder's z axis turned onto x.
    let s = std::f64::consts::FRAC_1_SQRT_2;
    def.parts[0].quat = [s, 0.0, s, 0.0];
    let scene = common::scene_with(vec![(def, [0.0, 0.0])]);
    let hand = scene.gripper.clone();
    let found = handles(&scene, DetectorConfig::default());
    let (top, grasp) = found
        .iter()
        .find(|(_, g)| closes_along_y(g) && g.approach[2] < -0.9)
        .expect("a handle from above across the cylinder");
    assert!(
        top.top > 0.0,
        "c lies {} below the top on a curved face",
        top.top
    );
    let tip_z = grasp.tip[2];
    assert!(
        tip_z < RADIUS,
        "fingertips at z = {tip_z:.4}, above the axis at {RADIUS}"
    );
    // Every full-length grasp from above keeps the palm off the cylinder.
    for (c, g) in &found {
        if c.grasp_depth >= hand.finger_length - 1e-9 && g.approach[2] < -0.9 {
            let palm_z = g.tip[2] - g.approach[2] * hand.finger_length;
            assert!(
                palm_z > 2.0 * RADIUS,
                "handle {}: the palm comes down to z = {palm_z:.4}, into the cylinder's top at {}",
                c.id,
                2.0 * RADIUS
            );
            let l = label(&scene, g, 0.5);
            assert!(l.collided.is_none(), "handle {}: {l:?}", c.id);
        }
    }
}
