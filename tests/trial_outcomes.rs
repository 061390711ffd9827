//! Physics trials end the way the physics says, and the analytic labels agree. A box on the table gripped
//! across its short side comes up (success); the same grasp 5 cm beyond the
//! box closes on air (no_contact); a hand brought up through the table is in
//! collision at the pre-grasp (pregrasp_collision); a heavy, slippery box
//! slides out of the fingers (slipped). Same inputs, same outcome.

mod common;

use edgegrasp::eval::label::{LabelFailure, label};
use edgegrasp::geometry::collision::Primitive;
use edgegrasp::gripper::GripperModel;
use edgegrasp::scene::{Scene, SceneCamera};
use edgegrasp::sim::mujoco::{Data, Model};
use edgegrasp::sim::trial::{Grasp, Outcome, TrialConfig, run_trial, trial_model};

const HALF: [f64; 3] = [0.06, 0.025, 0.02];

fn box_scene(mass: f64) -> Scene {
    let camera = SceneCamera {
        preset: "kinect_v1".into(),
        pos: [0.05, -0.15, 0.6],
        xyaxes: [1.0, 0.0, 0.0, 0.0, 0.97, 0.243],
        fovy_deg: 49.134,
        width: 640,
        height: 480,
    };
    common::single_object_scene(Primitive::Box { half: HALF }, HALF[2], mass, camera)
}

fn trial(xml: &str, tip: [f64; 3], approach: [f64; 3]) -> Outcome {
    let model = Model::from_xml_str(xml).unwrap();
    let mut data = Data::new(&model).unwrap();
    let grasp = Grasp {
        tip,
        approach,
        closing: [0.0, 1.0, 0.0],
        opening: 0.08,
    };
    run_trial(
        &mut data,
        &GripperModel::franka_hand(),
        &grasp,
        "obj_0",
        &TrialConfig::default(),
    )
    .unwrap()
    .outcome
}

/// Fingertips 2.5 cm below the top face, coming straight down.
const DOWN: [f64; 3] = [0.0, 0.0, -1.0];
const TIP: [f64; 3] = [0.0, 0.0, 2.0 * HALF[2] - 0.025];

#[test]
fn box_gripped_across_its_short_side_comes_up() {
    let scene = box_scene(0.15);
    let model = Model::from_xml_str(&scene.mjcf()).unwrap();
    let mut data = Data::new(&model).unwrap();
    let grasp = Grasp {
        tip: TIP,
        approach: DOWN,
        closing: [0.0, 1.0, 0.0],
        opening: 0.08,
    };
    assert!(
        label(&scene, &grasp, 0.5).label,
        "a true handle by the label too"
    );
    let r = run_trial(
        &mut data,
        &GripperModel::franka_hand(),
        &grasp,
        "obj_0",
        &TrialConfig::default(),
    )
    .unwrap();
    assert_eq!(r.outcome, Outcome::Success, "{r:?}");
    assert!(
        (r.target_rise - 0.1).abs() < 0.01,
        "box rose {:.3} m",
        r.target_rise
    );
    assert_eq!(r.lifted, vec!["obj_0".to_string()]);
    // Deterministic: the same trial again gives the same numbers.
    let mut again = Data::new(&model).unwrap();
    let r2 = run_trial(
        &mut again,
        &GripperModel::franka_hand(),
        &grasp,
        "obj_0",
        &TrialConfig::default(),
    )
    .unwrap();
    assert_eq!(r, r2);
}

/// A trial's model steps as its config says, the box comes up at 1 ms
/// steps as at 2 ms, and a model compiled at another step than the
/// config's is refused (it would run the trial at the model's).
#[test]
fn a_trial_steps_at_its_configured_time_step() {
    let scene = box_scene(0.15);
    let grasp = Grasp {
        tip: TIP,
        approach: DOWN,
        closing: [0.0, 1.0, 0.0],
        opening: 0.08,
    };
    let hand = GripperModel::franka_hand();
    let at = |timestep: f64| {
        let config = TrialConfig {
            timestep,
            ..TrialConfig::default()
        };
        let model = trial_model(&scene.mjcf(), &config).unwrap();
        assert_eq!(model.timestep(), timestep);
        let mut data = Data::new(&model).unwrap();
        run_trial(&mut data, &hand, &grasp, "obj_0", &config).unwrap()
    };
    let (fine, coarse) = (at(0.001), at(0.002));
    for r in [&fine, &coarse] {
        assert_eq!(r.outcome, Outcome::Success, "{r:?}");
        assert!((r.target_rise - 0.1).abs() < 0.01, "{r:?}");
    }

    // The scene's own model steps 2 ms apart: a 1 ms trial on it is refused.
    let model = Model::from_xml_str(&scene.mjcf()).unwrap();
    let mut data = Data::new(&model).unwrap();
    let config = TrialConfig {
        timestep: 0.001,
        ..TrialConfig::default()
    };
    let refused = run_trial(&mut data, &hand, &grasp, "obj_0", &config);
    assert!(
        refused
            .as_ref()
            .is_err_and(|e| e.to_string().contains("trial_model")),
        "{refused:?}"
    );
}

#[test]
fn grasp_five_centimetres_beyond_the_box_closes_on_nothing() {
    let off = [HALF[0] + 0.05, 0.0, TIP[2]];
    let scene = box_scene(0.15);
    assert_eq!(trial(&scene.mjcf(), off, DOWN), Outcome::NoContact);
    let l = label(
        &scene,
        &Grasp {
            tip: off,
            approach: DOWN,
            closing: [0.0, 1.0, 0.0],
            opening: 0.08,
        },
        0.5,
    );
    assert_eq!((l.label, l.failure), (false, Some(LabelFailure::NoContact)));
}

#[test]
fn hand_coming_up_through_the_table_collides_at_the_pregrasp() {
    assert_eq!(
        trial(
            &box_scene(0.15).mjcf(),
            [0.0, 0.0, HALF[2]],
            [0.0, 0.0, 1.0]
        ),
        Outcome::PregraspCollision
    );
}

#[test]
fn heavy_slippery_box_slips_out_of_the_fingers() {
    // 5 kg at friction 0.05 (given priority, so it wins over the pads'):
    // 2 x 70 N x 0.05 = 7 N of friction against 49 N of weight.
    let xml = box_scene(5.0).mjcf().replace(
        r#"friction="0.8 0.01 0.0002" condim="6""#,
        r#"friction="0.05 0.001 0.0001" condim="6" priority="2""#,
    );
    assert!(xml.contains("priority"));
    assert_eq!(trial(&xml, TIP, DOWN), Outcome::Slipped);
}

/// The whole loop on one box: render, detect, execute the top-ranked handle.
#[test]
fn detectors_top_handle_on_a_box_lifts_it() {
    use edgegrasp::detector::{Detector, DetectorConfig};
    use edgegrasp::sim::mujoco::{RenderOptions, Renderer};
    let scene = box_scene(0.15);
    let xml = scene.mjcf();
    let model = Model::from_xml_str(&xml).unwrap();
    let mut data = Data::new(&model).unwrap();
    let mut renderer = Renderer::new(&model).unwrap();
    let options = RenderOptions {
        hidden_groups: vec![edgegrasp::gripper::GRIPPER_GEOM_GROUP],
        ..Default::default()
    };
    let view = edgegrasp::sim::render_camera(&mut renderer, &mut data, "camera", &options).unwrap();
    let hand = GripperModel::franka_hand();
    let detection = Detector::new(DetectorConfig::default(), hand.clone()).detect(&view.frame);
    let top = detection.handles().next().expect("a handle on the box");
    let grasp = edgegrasp::eval::grasp::grasp_from_handle(
        top,
        &view.frame.world_from_camera.unwrap(),
        &hand,
    );
    assert!(
        label(&scene, &grasp, 0.5).label,
        "the top handle is a true handle: {:?}",
        label(&scene, &grasp, 0.5)
    );
    let r = run_trial(&mut data, &hand, &grasp, "obj_0", &TrialConfig::default()).unwrap();
    assert_eq!(r.outcome, Outcome::Success, "{r:?} for {grasp:?}");
}

/// `single_objects` scene 4's battery (a cylinder 2.6 cm across, lying) and
/// its hypothesis 3, whose fingertips close just below the battery's top
/// from a tilted approach. Commanded shut at once, MuJoCo's fingers slammed
/// in at metres a second and drove the battery 9.7 mm into the table, with
/// 2.5 kN on it; closing at the gripper's speed, the battery sinks less
/// than 1 mm and no contact presses with more than 200 N (35 N here, with
/// a 70 N finger force).
#[test]
fn fingers_closing_at_the_grippers_speed_do_not_drive_a_battery_into_the_table() {
    let battery = edgegrasp::scene::objects::by_name("battery").unwrap();
    let mut scene = common::scene_with(vec![(battery, [0.0, 0.0])]);
    scene.objects[0].pos = [0.002832, -0.007023, 0.012993];
    scene.objects[0].quat = [-0.621612, -0.621612, 0.337044, 0.337044];
    let grasp = Grasp {
        tip: [0.003808, -0.006979, 0.009896],
        approach: [-0.229176, 0.346554, -0.909603],
        closing: [0.819452, 0.573024, 0.011857],
        opening: 0.058675,
    };
    let model = Model::from_xml_str(&scene.mjcf()).unwrap();
    let table = model
        .id(edgegrasp::sim::mujoco::ObjectKind::Geom, "table")
        .unwrap();
    // The state at the end of the close: how deep the battery is in the
    // table, and the largest force on it.
    let closed = |closing_speed: f64| {
        let mut data = Data::new(&model).unwrap();
        let config = TrialConfig {
            closing_speed,
            lift: 0.0,
            hold_s: 0.0,
            ..TrialConfig::default()
        };
        run_trial(&mut data, &scene.gripper, &grasp, "obj_0", &config).unwrap();
        let depth = data
            .contacts()
            .filter(|c| c.geom1 == table || c.geom2 == table)
            .map(|c| -c.dist)
            .fold(0.0, f64::max);
        let force = data.contacts().map(|c| c.normal_force).fold(0.0, f64::max);
        (depth, force)
    };
    let (depth, force) = closed(TrialConfig::default().closing_speed);
    assert!(
        depth < 0.001,
        "the battery sank {depth:.4} m into the table"
    );
    assert!(force < 200.0, "a contact pressed with {force:.0} N");
    let (slammed_depth, _) = closed(1e3);
    assert!(
        slammed_depth > 0.005,
        "commanded shut at once, the battery sank only {slammed_depth:.4} m"
    );
}

/// The close ends once the squeeze is at rest, and the hold once the world
/// is: the box gripped across its 5 cm side comes up as it does when the
/// close runs its full 0.6 s and the hold its full 0.5 s, to within a tenth
/// of a millimetre, and sooner (the fingers, 8 cm apart, shut on it within
/// 0.15 s at 0.1 m/s; the lifted box is still well before the hold ends).
#[test]
fn a_close_or_hold_that_ends_at_rest_lifts_the_box_as_the_full_ones_do() {
    let scene = box_scene(0.15);
    let model = Model::from_xml_str(&scene.mjcf()).unwrap();
    let grasp = Grasp {
        tip: TIP,
        approach: DOWN,
        closing: [0.0, 1.0, 0.0],
        opening: 0.08,
    };
    let lifted = |close_rest_speed: f64, hold_rest_speed: f64| {
        let mut data = Data::new(&model).unwrap();
        let config = TrialConfig {
            close_rest_speed,
            hold_rest_speed,
            ..TrialConfig::default()
        };
        run_trial(
            &mut data,
            &GripperModel::franka_hand(),
            &grasp,
            "obj_0",
            &config,
        )
        .unwrap()
    };
    let c = TrialConfig::default();
    let full = lifted(0.0, 0.0);
    let protocol = c.pregrasp_offset / c.speed + c.close_s + c.lift / c.speed + c.hold_s;
    assert!(
        (full.simulated_s - protocol).abs() < 0.01,
        "the full trial ran {:.3} s of a {protocol:.3} s protocol",
        full.simulated_s
    );
    assert_eq!(full.outcome, Outcome::Success, "{full:?}");
    for (what, early) in [
        ("close", lifted(c.close_rest_speed, 0.0)),
        ("hold", lifted(0.0, c.hold_rest_speed)),
        (
            "close and hold",
            lifted(c.close_rest_speed, c.hold_rest_speed),
        ),
    ] {
        assert_eq!(early.outcome, Outcome::Success, "{what}: {early:?}");
        assert!(
            (early.target_rise - full.target_rise).abs() < 1e-4,
            "rose {:.5} m after the early {what}, {:.5} m after the full one",
            early.target_rise,
            full.target_rise
        );
        assert!(
            early.simulated_s < protocol - 0.2,
            "the early {what} ran {:.3} s of a {protocol:.3} s protocol",
            early.simulated_s
        );
    }
}
