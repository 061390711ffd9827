//! Ablation and weight sweep from a small hand-written candidates.csv, against
//! numbers worked out by hand (weights 1/3 each, c_z normalised over each
//! frame's survivors with a 5 cm floor).

use edgegrasp::detector::DetectorConfig;
use edgegrasp::detector::cost::RankParams;
use edgegrasp::eval::experiments;
use std::process::Command;

// Frame 0: c0 and c1 pass everything; c2 fails the parallel test, c3 the occlusion test.
// Frame 1: c0 passes everything; c1 fails both.
const CSV: &str = "scene,object,candidate,stage,pass_parallel,pass_occlusion,rank,duplicate_of,segment,centre_offset,cost,a_b,a_axis,center_x,center_y,c_z,closing_x,closing_y,closing_z,width,grasp_depth,approach_down,label,label_reason,outcome,success,trial_ms
0,box,0,3,1,1,1,,0,0.0,0.1667,0.0,0.5,0.0,0.0,0.50,1,0,0,0.05,0.02,1.0,1,,slipped,0,2000
0,box,1,3,1,1,2,,0,0.0,0.2333,0.2,0.0,0.1,0.0,0.60,1,0,0,0.05,0.02,1.0,1,,success,1,2000
0,box,2,1,0,1,,,0,0.0,,,,0.2,0.0,0.55,1,0,0,0.05,0.02,1.0,0,collision,success,1,2000
0,box,3,2,1,0,,,0,0.0,0.3333,0.0,0.0,0.3,0.0,0.70,1,0,0,0.05,0.02,1.0,0,not_antipodal,slipped,0,2000
1,cup,0,3,1,1,1,,1,0.0,0.0667,0.1,0.1,0.0,0.0,0.40,1,0,0,0.05,0.02,1.0,0,not_antipodal,no_contact,0,1500
1,cup,1,1,0,0,,,1,0.0,,0.0,0.0,0.1,0.0,0.45,1,0,0,0.05,0.02,1.0,1,,success,1,2000
";

fn rows() -> Vec<edgegrasp::eval::summary::CandidateRow> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("candidates.csv");
    std::fs::write(&path, CSV).unwrap();
    experiments::read_candidates(&path).unwrap()
}

fn params() -> RankParams {
    RankParams::from_config(&DetectorConfig::default())
}

/// Equal weights, the detector's other ranking parameters.
fn thirds() -> RankParams {
    RankParams {
        w: [1.0 / 3.0; 3],
        ..params()
    }
}

#[test]
fn ablation_matches_the_hand_computation() {
    let table = experiments::ablate(&rows(), 2, &thirds());
    let got: Vec<(&str, u64, u64, f64)> = table
        .iter()
        .map(|r| {
            (
                r.stages.as_str(),
                (r.precision.rate * r.precision.n as f64).round() as u64,
                r.precision.n,
                r.success_at1.rate,
            )
        })
        .collect();
    // gap: 3 true of 6; +parallel: c0, c1 (f0) true, c3, c0 (f1) not: 2 of 4;
    // +occlusion: c0, c1 true, c2, c0 (f1) not: 2 of 4; all three: 2 of 3.
    // success@1: in frame 0 c0 ranks first everywhere (cost 1/6 against 0.233 and
    // 1/3, or 1/6 against 0.4), and it slipped; frame 1's c0 found nothing: 0 of 2.
    assert_eq!(
        got,
        vec![
            ("gap", 3, 6, 0.0),
            ("gap+parallel", 2, 4, 0.0),
            ("gap+occlusion", 2, 4, 0.0),
            ("gap+parallel+occlusion", 2, 3, 0.0)
        ]
    );
    assert!(table.iter().all(|r| r.success_at1.n == 2));
    // A third frame that produced no hypothesis at all is a failed pick too.
    let with_empty_frame = experiments::ablate(&rows(), 3, &thirds());
    assert!(with_empty_frame.iter().all(|r| r.success_at1.n == 3));
}

// The Pas & Platt baseline's rows. Frame 0: c0 a hypothesis only, c1
// antipodal, c2 and c3 handles ranked 2 and 1. Frame 1: two hypotheses.
const PAS_PLATT_CSV: &str = "scene,object,candidate,stage,pass_parallel,pass_occlusion,rank,duplicate_of,segment,centre_offset,cost,a_b,a_axis,center_x,center_y,c_z,closing_x,closing_y,closing_z,width,grasp_depth,approach_down,label,label_reason,outcome,success,trial_ms,detector
0,box,3,3,1,1,1,,40,0.0,,,,0.0,0.0,0.5,1,0,0,0.05,0.02,1.0,0,collision,slipped,0,2000,pas_platt
0,box,2,3,1,1,2,,30,0.0,,,,0.0,0.0,0.5,1,0,0,0.05,0.02,1.0,1,,success,1,2000,pas_platt
0,box,0,1,0,0,,,10,0.0,,,,0.0,0.0,0.5,1,0,0,0.05,0.02,1.0,1,,slipped,0,2000,pas_platt
0,box,1,2,1,0,,,20,0.0,,,,0.0,0.0,0.5,1,0,0,0.05,0.02,1.0,0,collision,success,1,2000,pas_platt
1,cup,1,1,0,0,,,60,0.0,,,,0.0,0.0,0.5,1,0,0,0.05,0.02,1.0,1,,slipped,0,2000,pas_platt
1,cup,0,1,0,0,,,50,0.0,,,,0.0,0.0,0.5,1,0,0,0.05,0.02,1.0,0,collision,success,1,2000,pas_platt
";

#[test]
fn the_baselines_ablation_executes_the_first_sample_or_the_top_handle() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("candidates.csv");
    std::fs::write(&path, PAS_PLATT_CSV).unwrap();
    let rows = experiments::read_candidates(&path).unwrap();
    // Three frames, the third with no row.
    let table = experiments::ablate(&rows, 3, &params());
    let got: Vec<(&str, u64, u64, u64)> = table
        .iter()
        .map(|r| {
            (
                r.stages.as_str(),
                r.precision.successes(),
                r.precision.n,
                r.success_at1.successes(),
            )
        })
        .collect();
    // hypotheses: labels true c0, c2 (f0), c1 (f1): 3 of 6; first ids f0 c0
    // (slipped), f1 c0 (lifted): 1 of 3 frames. + antipodal: c1, c2, c3, one
    // true; f0's first is c1 (lifted), f1 none: 1 of 3. + handles: c2, c3, one
    // true; rank 1 is c3 (slipped): 0 of 3.
    assert_eq!(
        got,
        vec![
            ("hypotheses", 3, 6, 1),
            ("hypotheses+antipodal", 1, 3, 1),
            ("hypotheses+antipodal+handles", 1, 2, 0)
        ]
    );
    assert!(table.iter().all(|r| r.success_at1.n == 3));
}

#[test]
fn near_duplicates_get_no_rank_in_the_experiments_either() {
    // Frame 0's c1 moved next to c0 (same segment, 5 mm away at the same
    // depth, same axis): at equal depth c1 is the better (f_c 0.2/3 against
    // 0.5/3), and c0, its near duplicate, is dropped from the ranking.
    let csv = CSV.replace(
        "0,box,1,3,1,1,2,,0,0.0,0.2333,0.2,0.0,0.1,0.0,0.60,",
        "0,box,1,3,1,1,2,,0,0.0,0.2333,0.2,0.0,0.005,0.0,0.50,",
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("candidates.csv");
    std::fs::write(&path, csv).unwrap();
    let rows = experiments::read_candidates(&path).unwrap();
    let frame0: Vec<&_> = rows.iter().filter(|r| r.scene == 0).collect();
    let ranked = experiments::rank_frame(&frame0, |r| r.stage == 3, &thirds());
    assert_eq!(
        ranked.iter().map(|r| r.candidate).collect::<Vec<_>>(),
        vec![1]
    );
}

#[test]
fn sweep_finds_the_weights_that_pick_the_handle_that_lifts() {
    let rows = rows();
    let sweep = experiments::sweep(&rows, 2, 11, &params());
    assert_eq!(sweep.len(), 66);
    // Frame 0's c1 (the one that lifts) wins only when 0.5 w2 > 0.2 w1 + w3;
    // the first such grid point (w1 ascending, then w2) is (0, 0.7, 0.3).
    let best = experiments::best(&sweep).unwrap();
    assert!(
        (best.w1 - 0.0).abs() < 1e-12
            && (best.w2 - 0.7).abs() < 1e-12
            && (best.w3 - 0.3).abs() < 1e-9,
        "{best:?}"
    );
    assert_eq!((best.at1.rate, best.at1.n), (0.5, 2));
    // success@5 pools every valid handle: 1 of 3, whatever the weights.
    assert!(
        sweep
            .iter()
            .all(|p| (p.at5.rate - 1.0 / 3.0).abs() < 1e-12 && p.at5.n == 3)
    );
    let at = |w1: f64, w2: f64| {
        sweep
            .iter()
            .find(|p| (p.w1 - w1).abs() < 1e-9 && (p.w2 - w2).abs() < 1e-9)
            .unwrap()
            .at1
            .rate
    };
    assert_eq!(
        (at(1.0, 0.0), at(0.0, 1.0), at(0.0, 0.0), at(0.0, 0.6)),
        (0.0, 0.5, 0.0, 0.0)
    );
}

#[test]
fn cli_writes_ablation_and_sweep_files() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    // A run folder as eval writes it: the rows, and a summary saying how
    // many frames the run had (two).
    let mut summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/results/baseline.json"
        ))
        .unwrap(),
    )
    .unwrap();
    summary["scenes"] = serde_json::json!(2);
    let summary = serde_json::to_vec(&summary).unwrap();
    let publish = |csv: &str| {
        let mut dir = edgegrasp::eval::rundir::RunDir::begin(&run).unwrap();
        dir.write("candidates.csv", csv.as_bytes()).unwrap();
        dir.write("summary.json", &summary).unwrap();
        dir.publish().unwrap();
    };
    // A folder without a manifest is no run: refused, naming the manifest.
    std::fs::create_dir(&run).unwrap();
    std::fs::write(run.join("candidates.csv"), CSV).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
        .args(["ablate", "--run", run.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.code() == Some(2) && err.contains("manifest.json"),
        "{err}"
    );
    std::fs::remove_dir_all(&run).unwrap();
    publish(CSV);
    let dir = &run;
    for args in [
        vec!["ablate", "--run"],
        vec!["sweep", "--steps", "11", "--run"],
    ] {
        let mut a = args.clone();
        a.push(dir.to_str().unwrap());
        let out = Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
            .args(&a)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    // Both added their files to the run, and the manifest lists them all.
    let manifest = edgegrasp::eval::rundir::verify(dir).unwrap();
    for f in [
        "candidates.csv",
        "ablation.csv",
        "ablation.md",
        "sweep.csv",
        "sweep.png",
    ] {
        assert!(dir.join(f).exists(), "{f} missing");
        assert!(
            manifest.files.iter().any(|e| e.path == f),
            "{f} not in the manifest"
        );
    }
    let sweep_csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    assert_eq!(sweep_csv.lines().count(), 67);
    let ablate = |dir: &std::path::Path| {
        let out = Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
            .args(["ablate", "--run", dir.to_str().unwrap()])
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    // candidates.csv changed after the run: exit 2, naming the file.
    std::fs::write(dir.join("candidates.csv"), "scene,object\n1,2\n").unwrap();
    let (code, err) = ablate(dir);
    assert!(
        code == Some(2) && err.contains("candidates.csv") && err.contains("manifest"),
        "{err}"
    );
    // A complete run whose candidates.csv is malformed: exit 2, naming the file.
    publish("scene,object\n1,2\n");
    let (code, err) = ablate(dir);
    assert!(code == Some(2) && err.contains("candidates.csv"), "{err}");
}
