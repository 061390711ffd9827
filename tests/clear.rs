//! Clutter removal (`edgegrasp clear`): rounds end for VGN's reasons, the
//! world carries over from attempt to attempt, and runs are deterministic.

mod common;

use common::{block, cuboid, scene_with as world};
use edgegrasp::eval::clear::{ClearRules, Round, RoundEnd, carry_over, run_round};
use edgegrasp::eval::run::EvalConfig;
use edgegrasp::geometry::collision::Primitive;
use edgegrasp::scene::{Scene, Suite};
use edgegrasp::sim::mujoco::{Data, Model, ObjectKind};
use edgegrasp::sim::trial::{Grasp, Outcome, TrialConfig, run_trial};
use std::process::Command;

fn round(scene: Scene) -> Round {
    run_round(scene, &EvalConfig::default(), &ClearRules::default(), false).unwrap()
}

use common::{BLUE, RED};

#[test]
fn two_separate_boxes_are_cleared_in_two_grasps() {
    let r = round(world(vec![
        (cuboid([0.015, 0.03, 0.02], 0.1, RED), [-0.1, 0.0]),
        (cuboid([0.015, 0.03, 0.02], 0.1, BLUE), [0.1, 0.05]),
    ]));
    let outcomes: Vec<Outcome> = r.attempts.iter().map(|a| a.outcome).collect();
    assert_eq!(outcomes, [Outcome::Success, Outcome::Success]);
    assert_eq!((r.placed, r.cleared, r.lost), (2, 2, 0));
    assert_eq!(r.end, RoundEnd::TableClear);
    assert_eq!(r.attempts[0].objects_left, 2);
    assert_eq!(r.attempts[1].objects_left, 1);
    assert!(r.worlds.last().unwrap().objects.is_empty());
    let summary = edgegrasp::eval::clear::summarize(
        &Suite::from_file(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/smoke.toml"),
        )
        .unwrap(),
        &EvalConfig::default(),
        &ClearRules::default(),
        &[r],
        Vec::new(),
    );
    assert_eq!((summary.gsr.rate, summary.gsr.n), (1.0, 2));
    assert_eq!((summary.dr.rate, summary.dr.n), (1.0, 2));
    assert_eq!(summary.ended.get("table_clear"), Some(&1));
}

#[test]
fn an_object_too_wide_for_the_hand_ends_the_round_at_once() {
    // 14 x 14 cm from above, against an 8 cm opening; 4 cm high from the side,
    // where one finger would go into the table.
    let r = round(world(vec![(
        cuboid([0.07, 0.07, 0.02], 0.5, RED),
        [0.0, 0.0],
    )]));
    assert_eq!(r.end, RoundEnd::NoHandle);
    assert!(r.attempts.is_empty());
    assert_eq!((r.placed, r.cleared), (1, 0));
}

#[test]
fn two_failures_in_a_row_end_the_round() {
    // 50 kg between two fingers of 70 N: every grasp slips.
    let r = round(world(vec![(
        cuboid([0.015, 0.03, 0.02], 50.0, RED),
        [0.0, 0.0],
    )]));
    assert_eq!(r.attempts.len(), 2, "{:?}", r.attempts);
    assert!(r.attempts.iter().all(|a| a.success == 0));
    assert_eq!(r.end, RoundEnd::ConsecutiveFailures);
    assert_eq!(r.cleared, 0);
}

#[test]
fn the_world_carries_over_where_the_physics_left_it() {
    // A 3 cm ball squeezed by fingertips 5 mm below its top, off its centre:
    // it squirts out between the fingers and rolls away.
    let ball = block("ball", Primitive::Sphere { radius: 0.03 }, 0.1, RED);
    let before = world(vec![(ball, [0.0, 0.0])]);
    let model = Model::from_xml_str(&before.mjcf()).unwrap();
    let mut data = Data::new(&model).unwrap();
    let grasp = Grasp {
        tip: [0.01, 0.0, 0.055],
        approach: [0.0, 0.0, -1.0],
        closing: [1.0, 0.0, 0.0],
        opening: 0.08,
    };
    let trial = run_trial(
        &mut data,
        &before.gripper,
        &grasp,
        "obj_0",
        &TrialConfig::default(),
    )
    .unwrap();
    assert_ne!(trial.outcome, Outcome::Success);
    let simulated = data.body_pos(model.id(ObjectKind::Body, "obj_0").unwrap());
    let next = carry_over(&before, &data, &trial.lifted).unwrap();
    assert!(next.up.is_empty() && next.fell.is_empty());
    let after = next.world.objects[0].pos;
    let moved = |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    assert!(
        moved(after, before.objects[0].pos) > 0.01,
        "the ball stayed: {after:?}"
    );
    assert!(
        moved(after, simulated) < 0.005,
        "{after:?} against the simulation's {simulated:?}"
    );
    // The next frame sees it there: its pixels centre on its new position.
    let view = next.world.render().unwrap();
    let frame = &view.clean.frame;
    let id = Model::from_xml_str(&next.world.mjcf())
        .unwrap()
        .id(ObjectKind::Body, "obj_0")
        .unwrap() as u32;
    let w = frame.width() as usize;
    let pixels: Vec<(f64, f64)> = view
        .clean
        .segmentation
        .iter()
        .enumerate()
        .filter(|&(_, &b)| b == id)
        .map(|(i, _)| ((i % w) as f64, (i / w) as f64))
        .collect();
    assert!(pixels.len() > 100);
    let n = pixels.len() as f64;
    let centroid = (
        pixels.iter().map(|p| p.0).sum::<f64>() / n,
        pixels.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let camera = frame.world_from_camera.unwrap().inverse();
    let c = camera * nalgebra::Point3::from(after);
    let expected = frame.intrinsics.pixel(&c.coords);
    assert!(
        (centroid.0 - expected[0]).hypot(centroid.1 - expected[1]) < 3.0,
        "ball pixels centre at {centroid:?}, its pose projects to {expected:?}"
    );
}

fn clear_smoke(out: &std::path::Path, jobs: &str) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
        .args([
            "clear",
            "--suite",
            concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/clear_smoke.toml"),
            "--out",
            out.to_str().unwrap(),
            "--jobs",
            jobs,
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read_to_string(out.join("rounds.csv")).unwrap()
}

#[test]
fn clear_smoke_is_deterministic_across_runs_and_jobs() {
    let dir = tempfile::tempdir().unwrap();
    let a = clear_smoke(&dir.path().join("a"), "1");
    let b = clear_smoke(&dir.path().join("b"), "2");
    let c = clear_smoke(&dir.path().join("c"), "2");
    assert!(a.lines().count() > 2, "{a}");
    assert_eq!(a, b);
    assert_eq!(b, c);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("a/summary.json")).unwrap())
            .unwrap();
    assert_eq!(
        summary["attempts"].as_u64().unwrap() as usize,
        a.lines().count() - 1
    );
    for key in ["gsr", "dr"] {
        let r = &summary[key];
        assert!(r["lo"].as_f64().unwrap() <= r["rate"].as_f64().unwrap());
        assert!(r["rate"].as_f64().unwrap() <= r["hi"].as_f64().unwrap());
    }
    let report = std::fs::read_to_string(dir.path().join("a/report.md")).unwrap();
    assert!(report.contains("GIGA") && report.contains("How rounds ended"));
    assert!(dir.path().join("a/rounds/round_0.png").exists());
}
