//! `edgegrasp eval --detector pas_platt`: the baseline sees the very frames
//! the paper's detector sees (identical colour images), and the run records
//! which detector ran and a hash of its configuration.

use std::process::Command;

fn eval(out: &std::path::Path, extra: &[&str]) -> serde_json::Value {
    let suite = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/smoke.toml");
    let mut args = vec!["eval", "--suite", suite, "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
        .args(&args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn both_detectors_see_the_same_frames_and_the_run_says_which_ran() {
    let dir = tempfile::tempdir().unwrap();
    // Few samples keep the baseline's hypotheses (each one a physics trial) few.
    let config = dir.path().join("pas_platt.toml");
    std::fs::write(&config, "num_samples = 8\nseed = 3\n").unwrap();
    let edge = eval(&dir.path().join("edge"), &[]);
    let base = eval(
        &dir.path().join("base"),
        &[
            "--detector",
            "pas_platt",
            "--config",
            config.to_str().unwrap(),
        ],
    );
    assert_eq!(edge["detector"], "edge");
    assert_eq!(base["detector"], "pas_platt");
    let hash = |s: &serde_json::Value| s["detector_config_sha256"].as_str().unwrap().to_string();
    assert_eq!(hash(&base).len(), 64);
    assert_ne!(hash(&edge), hash(&base));
    assert!(
        base["candidates"].as_u64().unwrap() > 0,
        "the baseline proposed nothing"
    );
    for i in 0..3 {
        let picture = |run: &str| {
            std::fs::read(
                dir.path()
                    .join(run)
                    .join(format!("scenes/scene_{i}_color.png")),
            )
            .unwrap()
        };
        assert!(
            picture("edge") == picture("base"),
            "scene {i}: the detectors saw different frames"
        );
    }
    let csv = std::fs::read_to_string(dir.path().join("base/candidates.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = header
        .iter()
        .position(|&h| h == "detector")
        .expect("a detector column");
    assert!(lines.all(|l| l.split(',').nth(at) == Some("pas_platt")));
    // ablate takes the baseline's own stages; its first row, all hypotheses,
    // is the run's hypothesis precision. sweep (the edge cost's weights) is refused.
    let run = |cmd: &str| {
        Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
            .args([cmd, "--run", dir.path().join("base").to_str().unwrap()])
            .output()
            .unwrap()
    };
    assert_eq!(run("ablate").status.code(), Some(0));
    let ablation = std::fs::read_to_string(dir.path().join("base/ablation.csv")).unwrap();
    let stages: Vec<&str> = ablation
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(
        stages,
        [
            "hypotheses",
            "hypotheses+antipodal",
            "hypotheses+antipodal+handles"
        ]
    );
    let first: Vec<&str> = ablation.lines().nth(1).unwrap().split(',').collect();
    let stage1 = &base["precision"]["stage1"];
    assert_eq!(
        first[4].parse::<u64>().unwrap(),
        stage1["n"].as_u64().unwrap()
    );
    assert!((first[1].parse::<f64>().unwrap() - stage1["rate"].as_f64().unwrap()).abs() < 1e-6);
    let o = run("sweep");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("candidates.csv"));
    let report = std::fs::read_to_string(dir.path().join("base/report.md")).unwrap();
    assert!(report.contains("detector pas_platt"), "{report}");
    assert!(report.contains("hand search"));
    // A baseline config with an unknown key is refused, naming the file.
    std::fs::write(&config, "num_sample = 8\n").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
        .args([
            "eval",
            "--suite",
            concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/smoke.toml"),
            "--out",
            dir.path().join("bad").to_str().unwrap(),
            "--detector",
            "pas_platt",
            "--config",
            config.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("pas_platt.toml"));
}

#[test]
fn the_nightly_gate_refuses_a_baseline_of_the_other_detector() {
    let dir = tempfile::tempdir().unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let o = Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
        .current_dir(root)
        .args([
            "nightly",
            "--detector",
            "pas_platt",
            "--out",
            dir.path().join("run").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("results/baseline.json") && err.contains("detector"),
        "{err}"
    );
    assert!(
        !dir.path().join("run").exists(),
        "a refused run left a folder"
    );
}
