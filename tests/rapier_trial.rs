//! The grasp trial in rapier3d against the same trial in MuJoCo: the same
//! grasps give the same outcome classes, the fingers press with the model's
//! force, and rapier's trial is deterministic.

mod common;

use common::{RED, cuboid, scene_with};
use edgegrasp::scene::Scene;
use edgegrasp::sim::mujoco::{Data, Model};
use edgegrasp::sim::rapier;
use edgegrasp::sim::trial::{Grasp, Outcome, TrialConfig, TrialResult, run_trial};

/// A 3 x 6 x 4 cm box of 100 g at the origin.
fn box_scene(mass: f64) -> Scene {
    scene_with(vec![(cuboid([0.015, 0.03, 0.02], mass, RED), [0.0, 0.0])])
}

/// From above, closing across the box's 3 cm side, fingertips 2.5 cm below
/// its top, `at` the fingertips' midpoint.
fn grasp(at: [f64; 3]) -> Grasp {
    Grasp {
        tip: at,
        approach: [0.0, 0.0, -1.0],
        closing: [1.0, 0.0, 0.0],
        opening: 0.06,
    }
}

fn both(scene: &Scene, g: &Grasp) -> (TrialResult, TrialResult) {
    let model = Model::from_xml_str(&scene.mjcf()).unwrap();
    let mut data = Data::new(&model).unwrap();
    let config = TrialConfig::default();
    let mujoco = run_trial(&mut data, &scene.gripper, g, "obj_0", &config).unwrap();
    let (rapier, _) =
        rapier::run_trial(&scene.rapier_world(), &scene.gripper, g, "obj_0", &config).unwrap();
    (mujoco, rapier)
}

#[test]
fn a_box_comes_up_in_both_engines_a_miss_and_a_grasp_into_the_table_fail_alike() {
    let scene = box_scene(0.1);
    let (m, r) = both(&scene, &grasp([0.0, 0.0, 0.015]));
    assert_eq!((m.outcome, r.outcome), (Outcome::Success, Outcome::Success));
    assert!(
        (r.target_rise - 0.10).abs() < 0.01,
        "rapier lifted it {:.4} m",
        r.target_rise
    );
    // 5 cm beside the box (the fingers' insides 2 cm clear of it).
    let (m, r) = both(&scene, &grasp([0.0, 0.08, 0.015]));
    assert_eq!(
        (m.outcome, r.outcome),
        (Outcome::NoContact, Outcome::NoContact)
    );
    // Fingertips 8 cm into the table: at the pre-grasp they are still 3 cm in.
    let (m, r) = both(&scene, &grasp([0.2, 0.0, -0.08]));
    assert_eq!(
        (m.outcome, r.outcome),
        (Outcome::PregraspCollision, Outcome::PregraspCollision)
    );
}

/// Rapier's close and hold end at rest on MuJoCo's rules: the box comes up
/// as it does after the full 0.6 s close and 0.5 s hold, to within a
/// millimetre, and sooner.
#[test]
fn rapiers_close_or_hold_that_ends_at_rest_lifts_the_box_as_the_full_ones_do() {
    let scene = box_scene(0.1);
    let run = |close_rest_speed: f64, hold_rest_speed: f64| {
        let config = TrialConfig {
            close_rest_speed,
            hold_rest_speed,
            ..TrialConfig::default()
        };
        let g = grasp([0.0, 0.0, 0.015]);
        rapier::run_trial(&scene.rapier_world(), &scene.gripper, &g, "obj_0", &config)
            .unwrap()
            .0
    };
    let c = TrialConfig::default();
    let full = run(0.0, 0.0);
    assert_eq!(full.outcome, Outcome::Success, "{full:?}");
    for (what, early) in [
        ("close", run(c.close_rest_speed, 0.0)),
        ("hold", run(0.0, c.hold_rest_speed)),
    ] {
        assert_eq!(early.outcome, Outcome::Success, "{what}: {early:?}");
        assert!(
            (early.target_rise - full.target_rise).abs() < 0.001,
            "rose {:.4} m after the early {what}, {:.4} m after the full one",
            early.target_rise,
            full.target_rise
        );
        assert!(
            early.simulated_s < full.simulated_s - 0.2,
            "the early {what}: {:.3} s against the full trial's {:.3} s",
            early.simulated_s,
            full.simulated_s
        );
    }
}

/// Nightly scene 109's cup, standing, gripped across its rim from above
/// (hypothesis 6): gravity turns it about the closing axis, which the pads'
/// torsional friction holds. With that friction acting through the fingers'
/// prismatic joints rather than on the palm, rapier let the cup swing out
/// and drop (it rose 1.6 cm); now it comes up the full 10 cm in both
/// engines (the pads' last normals judge rapier's a slip, so the rise is
/// what this checks).
#[test]
fn a_cup_gripped_across_its_rim_comes_up_in_both_engines() {
    let scene = lone(
        "cup_with_handle",
        [0.022976, 0.115283, 0.047496],
        [-0.428793, 0.0, 0.0, 0.903403],
    );
    let g = Grasp {
        tip: [0.017333, 0.142911, 0.050610],
        approach: [-0.003080, -0.009509, -0.999950],
        closing: [0.970907, 0.239399, -0.005267],
        opening: 0.078255,
    };
    let (m, r) = both(&scene, &g);
    assert_eq!(m.outcome, Outcome::Success, "{m:?}");
    assert!(
        r.target_rise > 0.09,
        "rapier lifted the cup {:.4} m",
        r.target_rise
    );
}

#[test]
fn a_heavy_slippery_box_slips_in_both_engines() {
    let mut scene = box_scene(5.0);
    scene.objects[0].def.friction = 0.05;
    scene.gripper.friction = 0.05;
    let (m, r) = both(&scene, &grasp([0.0, 0.0, 0.015]));
    assert_eq!((m.outcome, r.outcome), (Outcome::Slipped, Outcome::Slipped));
}

#[test]
fn each_finger_presses_with_the_force_limit_and_the_trial_repeats_exactly() {
    let scene = box_scene(0.1);
    let run = || {
        rapier::run_trial(
            &scene.rapier_world(),
            &scene.gripper,
            &grasp([0.0, 0.0, 0.015]),
            "obj_0",
            &TrialConfig::default(),
        )
        .unwrap()
    };
    let (result, mut world) = run();
    assert_eq!(result.outcome, Outcome::Success);
    let limit = scene.gripper.finger_force;
    for f in world.pad_forces("obj_0") {
        assert!(
            (f - limit).abs() <= 0.1 * limit,
            "a pad presses with {f:.1} N, the limit is {limit} N"
        );
    }
    let (again, mut world2) = run();
    assert_eq!(result, again);
    world2.pad_forces("obj_0");
    assert_eq!(world.body_position("obj_0"), world2.body_position("obj_0"));
    assert_eq!(world.finger_positions(), world2.finger_positions());
}

/// A box at rest on the table stays within 20 micrometres of MuJoCo's rest
/// in both engines: the table's contacts are as stiff in rapier as the
/// objects' (rapier's default for contacts with a fixed body, 60 Hz at
/// damping ratio 10, let it sink 72 micrometres).
#[test]
fn a_box_at_rest_on_the_table_stays_within_20_micrometres_in_both_engines() {
    let (mujoco, rapier) = held_in_both(&box_scene(0.1));
    assert!(
        mujoco < 2e-5,
        "the box moved {:.1} um in MuJoCo",
        mujoco * 1e6
    );
    assert!(
        rapier < 2e-5,
        "the box moved {:.1} um in rapier",
        rapier * 1e6
    );
}

/// A battery (a cylinder 2.6 cm across) lying on its side: rapier has no
/// rolling friction of its own, and without the one the trial adds, it
/// rolled 5 mm off its rest within the second.
#[test]
fn a_cylinder_lying_on_the_table_does_not_roll_away_in_rapier() {
    let battery = edgegrasp::scene::objects::by_name("battery").unwrap();
    let radius = battery.bounds().1.x;
    let mut scene = scene_with(vec![(battery, [0.0, 0.0])]);
    let lying = std::f64::consts::FRAC_PI_4.cos();
    scene.objects[0].quat = [lying, lying, 0.0, 0.0];
    scene.objects[0].pos[2] = radius;
    let drift = rapier::hold_still(&scene.rapier_world(), &scene.gripper, 1.0);
    assert!(drift < 0.002, "the battery moved {drift:.4} m in 1 s");
}

/// How far the scene's objects move in 1 s of MuJoCo and of rapier (m).
fn held_in_both(scene: &Scene) -> (f64, f64) {
    let model = Model::from_xml_str(&scene.mjcf()).unwrap();
    let mut data = Data::new(&model).unwrap();
    data.forward();
    let id = |o: &edgegrasp::scene::SceneObject| {
        model
            .id(edgegrasp::sim::mujoco::ObjectKind::Body, &o.body)
            .unwrap()
    };
    let start: Vec<[f64; 3]> = scene.objects.iter().map(|o| data.body_pos(id(o))).collect();
    data.step_for(1.0).unwrap();
    let mujoco = scene
        .objects
        .iter()
        .zip(&start)
        .map(|(o, s)| {
            let p = data.body_pos(id(o));
            (0..3).map(|k| (p[k] - s[k]).powi(2)).sum::<f64>().sqrt()
        })
        .fold(0.0, f64::max);
    let rapier = rapier::hold_still(&scene.rapier_world(), &scene.gripper, 1.0);
    (mujoco, rapier)
}

fn lone(name: &str, pos: [f64; 3], quat: [f64; 4]) -> Scene {
    let mut scene = scene_with(vec![(
        edgegrasp::scene::objects::by_name(name).unwrap(),
        [0.0, 0.0],
    )]);
    scene.objects[0].pos = pos;
    scene.objects[0].quat = quat;
    scene
}

/// `clutter_pile` scene 7's cup, as MuJoCo settled it near the table's
/// edge: its handle, past the edge, rests on MuJoCo's table plane. With a
/// table box of the table's size in rapier the cup rolled off (0.9 m).
#[test]
fn a_cup_whose_handle_overhangs_the_tables_edge_rests_in_both_engines() {
    let scene = lone(
        "cup_with_handle",
        [-0.052591, 0.279266, 0.039994],
        [0.301894, -0.615466, -0.348140, 0.639422],
    );
    let (mujoco, rapier) = held_in_both(&scene);
    assert!(mujoco < 0.001, "MuJoCo moved the cup {mujoco:.4} m");
    assert!(rapier < 0.002, "rapier moved the cup {rapier:.4} m");
}

/// `clutter_pile` scene 43's coffee jar, leaning on the top edge of the
/// bin's wall and standing on one point of its lid's rim. Rapier has no
/// torsional friction of its own, and without the one the trial adds the
/// jar spun about that point and slid 78 mm.
#[test]
fn a_jar_leaning_on_the_bins_wall_rests_in_both_engines() {
    let mut scene = lone(
        "coffee_jar",
        [0.148484, 0.034616, 0.079937],
        [0.381636, 0.258475, -0.887325, -0.014111],
    );
    scene.support = edgegrasp::scene::suite::Support::Bin;
    let (mujoco, rapier) = held_in_both(&scene);
    assert!(mujoco < 0.001, "MuJoCo moved the jar {mujoco:.4} m");
    assert!(rapier < 0.002, "rapier moved the jar {rapier:.4} m");
}

/// `clutter_pile` scenes 2 and 4 as MuJoCo settles them. In scene 2 a
/// bottle brush stands on the rim of its head and leans on a tissue pack,
/// one point contact on each, held by torsional friction about the line
/// through the two points. With the rolling and torsional friction applied
/// as impulses after each rapier step, not in its solve, the brush tipped
/// over (153 mm) and scene 4 moved 6.9 mm.
#[test]
fn piles_settled_in_mujoco_rest_in_rapier_within_2_mm() {
    let suite = edgegrasp::scene::suite::Suite::from_file(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/clutter_pile.toml"
    )))
    .unwrap();
    for index in [2, 4] {
        let scene = edgegrasp::scene::generate::generate(&suite, index).unwrap();
        let (mujoco, rapier) = held_in_both(&scene);
        assert!(mujoco < 0.001, "scene {index}: MuJoCo moved {mujoco:.4} m");
        assert!(rapier < 0.002, "scene {index}: rapier moved {rapier:.4} m");
    }
}

#[test]
fn eval_with_both_engines_reports_their_agreement() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
        .args([
            "eval",
            "--suite",
            concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/smoke.toml"),
            "--out",
            out.to_str().unwrap(),
            "--engine",
            "both",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = edgegrasp::eval::experiments::read_candidates(&out.join("candidates.csv")).unwrap();
    assert!(!rows.is_empty());
    assert!(rows.iter().all(|r| r.outcome_rapier.is_some()));
    let agree = rows
        .iter()
        .filter(|r| r.success_rapier == Some(r.success))
        .count();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let e = &summary["engines"];
    assert_eq!(summary["engine"], "both");
    assert_eq!(e["agreement"]["n"].as_u64().unwrap() as usize, rows.len());
    let rate = e["agreement"]["rate"].as_f64().unwrap();
    assert!((rate - agree as f64 / rows.len() as f64).abs() < 1e-9);
    let confused: u64 = e["confusion"]
        .as_object()
        .unwrap()
        .values()
        .flat_map(|m| m.as_object().unwrap().values())
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(confused as usize, rows.len());
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("MuJoCo against rapier3d"), "{report}");
}

#[test]
fn replay_reproduces_evals_outcomes_and_writes_the_trajectories() {
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let suite = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/smoke.toml");
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    run(&[
        "eval",
        "--suite",
        suite,
        "--out",
        &p("run"),
        "--engine",
        "both",
    ]);
    let rows =
        edgegrasp::eval::experiments::read_candidates(&dir.path().join("run/candidates.csv"))
            .unwrap();
    let row = rows
        .iter()
        .find(|r| r.scene == 1)
        .expect("a hypothesis in scene 1");
    run(&[
        "scene",
        "--suite",
        suite,
        "--index",
        "1",
        "--out",
        &p("scene"),
    ]);
    let candidate = row.candidate.to_string();
    run(&[
        "replay",
        "--scene",
        &p("scene"),
        "--candidate",
        &candidate,
        "--out",
        &p("replay"),
    ]);
    let replay: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("replay/replay.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(replay["mujoco"]["outcome"], row.outcome.as_str());
    assert_eq!(
        replay["rapier"]["outcome"],
        row.outcome_rapier.unwrap().as_str()
    );
    for engine in ["mujoco", "rapier"] {
        let csv =
            std::fs::read_to_string(dir.path().join(format!("replay/trajectory_{engine}.csv")))
                .unwrap();
        assert!(csv.lines().any(|l| l.contains(",gripper_finger_plus,")));
        assert!(csv.lines().any(|l| l.contains(",obj_0,")));
    }
    // A candidate the frame does not have: exit 2, naming the scene file.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
        .args([
            "replay",
            "--scene",
            &p("scene"),
            "--candidate",
            "99999",
            "--out",
            &p("bad"),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("scene.json"));
}
