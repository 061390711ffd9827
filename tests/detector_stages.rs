//! Stages are switches, and the cost is the paper's formula. On one cluttered
//! frame: every hypothesis keeps each test's own verdict whatever the others
//! said, switching a test off passes exactly the candidates it rejected, the
//! gap stage off admits more hypotheses, and each cost equals
//! w1 a_b + w2 a_axis + w3 c_z with c_z normalised over the valid handles.
//! (A floating plate above the clutter gives the occlusion filter something
//! in the gripper's path that is not at the grasp.)

mod common;

use edgegrasp::detector::{Candidate, Detector, DetectorConfig, Stages};
use edgegrasp::gripper::GripperModel;
use std::collections::BTreeSet;

const CLUTTER: &str = r#"
  <body pos="0 0 .015" euler="0 0 20"><geom type="box" size=".08 .025 .015" rgba=".8 .2 .1 1"/></body>
  <body pos=".1 .08 .05"><geom type="cylinder" size=".03 .05" rgba=".1 .3 .8 1"/></body>
  <body pos="-.1 .09 .02" euler="0 90 0"><geom type="cylinder" size=".02 .06" rgba=".9 .8 .1 1"/></body>
  <body pos=".12 -.08 .03"><geom type="box" size=".07 .06 .03" rgba=".3 .7 .3 1"/></body>
  <body pos="-.1 -.09 .1" euler="0 0 -30"><geom type="box" size=".03 .03 .1" rgba=".6 .3 .7 1"/></body>
  <body pos="-.02 .12 .012"><geom type="box" size=".05 .012 .012" rgba=".9 .9 .9 1"/></body>
  <body pos="0 .09 .16" euler="0 0 20"><geom type="box" size=".08 .02 .01" rgba=".5 .5 .5 1"/></body>"#;

fn run(stages: Stages) -> Vec<Candidate> {
    let cam = common::camera_looking_down([0.0, 0.0, 0.0], 0.65, 20.0);
    let view = common::render_xml(&common::world(640, 480, CLUTTER, &cam.xml("cam")), "cam");
    let config = DetectorConfig {
        stages,
        ..Default::default()
    };
    let mut c = Detector::new(config, GripperModel::franka_hand())
        .detect(&view.frame)
        .candidates;
    c.sort_by_key(|c| c.id);
    c
}

/// The candidates that passed every test (ranked, or near duplicates of a ranked one).
fn valid(c: &[Candidate]) -> BTreeSet<usize> {
    c.iter().filter(|c| c.is_valid()).map(|c| c.id).collect()
}

#[test]
fn switching_a_test_off_passes_exactly_what_it_rejected() {
    let on = |gap, parallel, occlusion| Stages {
        gap,
        parallel,
        occlusion,
        support: true,
    };
    let all = run(on(true, true, true));
    assert!(all.len() >= 10, "only {} hypotheses", all.len());
    let rejected_by = |f: fn(&Candidate) -> bool| all.iter().filter(|c| !f(c)).count();
    assert!(rejected_by(|c| c.pass_parallel) > 0 && rejected_by(|c| c.pass_occlusion) > 0);
    assert!(!valid(&all).is_empty());

    let no_parallel = run(on(true, false, true));
    let no_occlusion = run(on(true, true, false));
    let neither = run(on(true, false, false));
    for other in [&no_parallel, &no_occlusion, &neither] {
        assert_eq!(
            other.len(),
            all.len(),
            "the gap stage decides the hypothesis set"
        );
        for (a, b) in all.iter().zip(other) {
            assert_eq!((a.center, a.closing), (b.center, b.closing));
        }
    }
    let expect = |f: fn(&Candidate) -> bool| -> BTreeSet<usize> {
        all.iter().filter(|c| f(c)).map(|c| c.id).collect()
    };
    assert_eq!(valid(&no_parallel), expect(|c| c.pass_occlusion));
    assert_eq!(valid(&no_occlusion), expect(|c| c.pass_parallel));
    assert_eq!(valid(&neither).len(), all.len());
    // Each test's own verdict does not depend on the others being on.
    for (a, b) in all.iter().zip(&no_parallel) {
        assert_eq!(a.pass_occlusion, b.pass_occlusion);
        assert!(b.pass_parallel);
    }
    for (a, b) in all.iter().zip(&no_occlusion) {
        assert_eq!(a.pass_parallel, b.pass_parallel);
        assert!(b.pass_occlusion);
    }
    // stage = the last stage passed in pipeline order.
    for c in &all {
        let expected = if !c.pass_parallel {
            1
        } else if !c.pass_occlusion {
            2
        } else {
            3
        };
        assert_eq!(c.stage, expected);
    }

    let no_gap = run(on(false, true, true));
    assert!(
        no_gap.len() > all.len(),
        "{} hypotheses without the gap test, {} with",
        no_gap.len(),
        all.len()
    );
    assert!(no_gap.iter().all(|c| c.pass_gap));
}

#[test]
fn cost_is_the_papers_formula() {
    let all = run(Stages::default());
    let config = DetectorConfig::default();
    let valid_z: Vec<f64> = all
        .iter()
        .filter(|c| c.is_valid() && c.features.is_some())
        .map(|c| c.center[2])
        .collect();
    let (lo, hi) = valid_z
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &z| (lo.min(z), hi.max(z)));
    let mut checked = 0;
    for c in &all {
        let (Some(f), Some(cost)) = (c.features, c.cost) else {
            assert!(c.cost.is_none() && c.lines.is_none());
            continue;
        };
        let c_z = ((f.c_z - lo) / (hi - lo).max(config.c_z_min_range)).clamp(0.0, 1.0);
        assert!((f.c_z_norm - c_z).abs() < 1e-12);
        let [plus, minus] = c.lines.unwrap();
        let a_b = 1.0 - plus.direction().dot(&minus.direction()).abs();
        assert!((f.a_b - a_b).abs() < 1e-12);
        let expected = config.w1 * f.a_b + config.w2 * f.a_axis + config.w3 * c_z;
        assert!(
            (cost - expected).abs() < 1e-12,
            "cost {cost} vs formula {expected}"
        );
        checked += 1;
    }
    assert!(checked >= 5, "only {checked} candidates had features");
    // Ranks run 1.. in ascending cost (to the configured resolution).
    let mut ranked: Vec<&Candidate> = all.iter().filter(|c| c.rank.is_some()).collect();
    ranked.sort_by_key(|c| c.rank);
    for (k, pair) in ranked.windows(2).enumerate() {
        assert_eq!(pair[0].rank, Some(k + 1));
        let (a, b) = (
            pair[0].cost.unwrap_or(f64::INFINITY),
            pair[1].cost.unwrap_or(f64::INFINITY),
        );
        assert!(
            a <= b + config.cost_resolution,
            "rank {} costs {a}, rank {} costs {b}",
            k + 1,
            k + 2
        );
    }
}
