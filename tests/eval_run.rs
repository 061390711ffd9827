//! `edgegrasp eval` on the smoke suite: one row per stage-1 hypothesis, the
//! same candidates.csv from two runs, and a summary that agrees with the rows.

mod common;

use std::process::Command;

#[test]
fn two_runs_of_eval_on_smoke_give_identical_candidates() {
    let dir = tempfile::tempdir().unwrap();
    let suite = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/smoke.toml");
    let mut csvs = Vec::new();
    for run in 0..2 {
        let out = dir.path().join(format!("run{run}"));
        let status = Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
            .args([
                "eval",
                "--suite",
                suite,
                "--out",
                out.to_str().unwrap(),
                "--jobs",
                if run == 0 { "1" } else { "2" },
            ])
            .output()
            .unwrap();
        assert!(
            status.status.success(),
            "{}",
            String::from_utf8_lossy(&status.stderr)
        );
        csvs.push((
            std::fs::read(out.join("candidates.csv")).unwrap(),
            std::fs::read(out.join("summary.json")).unwrap(),
        ));
    }
    assert!(
        csvs[0].0 == csvs[1].0,
        "candidates.csv differs between runs (1 and 2 threads)"
    );

    let mut reader = csv::Reader::from_reader(&csvs[0].0[..]);
    let header = reader.headers().unwrap().clone();
    for col in [
        "scene",
        "object",
        "candidate",
        "stage",
        "pass_parallel",
        "pass_occlusion",
        "rank",
        "cost",
        "a_b",
        "a_axis",
        "c_z",
        "width",
        "label",
        "label_reason",
        "outcome",
        "success",
        "trial_ms",
        "detector",
    ] {
        assert!(
            header.iter().any(|h| h == col),
            "candidates.csv lacks {col}"
        );
    }
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.unwrap()).collect();
    assert!(rows.len() >= 5, "only {} candidates", rows.len());
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let summary: serde_json::Value = serde_json::from_slice(&csvs[0].1).unwrap();
    assert_eq!(summary["candidates"].as_u64().unwrap() as usize, rows.len());
    assert_eq!(summary["scenes"], 3);
    let successes = rows.iter().filter(|r| &r[col("success")] == "1").count();
    assert_eq!(
        summary["success"]["all"]["n"].as_u64().unwrap() as usize,
        rows.len()
    );
    let rate = summary["success"]["all"]["rate"].as_f64().unwrap();
    assert!((rate - successes as f64 / rows.len() as f64).abs() < 1e-12);
    let survivors = rows.iter().filter(|r| &r[col("stage")] == "3").count();
    assert_eq!(
        summary["precision"]["stage3"]["n"].as_u64().unwrap() as usize,
        survivors
    );
    for r in &rows {
        // success is the trial's outcome; stage agrees with the per-test verdicts.
        assert_eq!(&r[col("success")] == "1", &r[col("outcome")] == "success");
        let (p, o) = (
            &r[col("pass_parallel")] == "1",
            &r[col("pass_occlusion")] == "1",
        );
        let stage: u8 = r[col("stage")].parse().unwrap();
        assert_eq!(
            stage,
            if !p {
                1
            } else if !o {
                2
            } else {
                3
            }
        );
        let duplicate = !r[col("duplicate_of")].is_empty();
        assert_eq!(r[col("rank")].is_empty(), stage != 3 || duplicate);
    }
    // success@1 counts every frame; ablate, from candidates.csv alone with
    // the detector's own ranking (tie rule and duplicates included), gives
    // the same number as the run's summary.
    let at1 = &summary["success"]["at1"];
    assert_eq!(at1["n"], 3);
    let run0 = dir.path().join("run0");
    let (code, _, err) = common::edgegrasp_in(&["ablate", "--run", "run0"], dir.path());
    assert_eq!(code, 0, "{err}");
    let table = std::fs::read_to_string(run0.join("ablation.csv")).unwrap();
    let all = table
        .lines()
        .find(|l| l.starts_with("gap+parallel+occlusion,"))
        .unwrap();
    let fields: Vec<&str> = all.split(',').collect();
    assert_eq!(fields[8], at1["n"].to_string(), "{all}");
    assert!(
        (fields[5].parse::<f64>().unwrap() - at1["rate"].as_f64().unwrap()).abs() < 1e-6,
        "{all}"
    );
}
