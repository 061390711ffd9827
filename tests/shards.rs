//! Sharded runs: three shards of the smoke suite merge into the run a single
//! `eval` writes; `merge` refuses shards that are not one run, or do not
//! cover it exactly once.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The binary's exit code and stderr.
fn edgegrasp(args: &[&str]) -> (i32, String) {
    let (code, _, err) = common::edgegrasp(args);
    (code, err)
}

fn eval(suite: &Path, out: &Path, shard: Option<&str>) {
    run("eval", suite, out, shard);
}

/// `edgegrasp COMMAND --suite SUITE --out OUT [--shard SHARD]`, which must succeed.
fn run(command: &str, suite: &Path, out: &Path, shard: Option<&str>) {
    let mut args = vec![
        command,
        "--suite",
        suite.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    if let Some(s) = shard {
        args.extend(["--shard", s]);
    }
    let (code, err) = edgegrasp(&args);
    assert_eq!(code, 0, "{err}");
}

fn merge(out: &Path, shards: &[&PathBuf]) -> (i32, String) {
    let mut args = vec!["merge", "--out", out.to_str().unwrap()];
    args.extend(shards.iter().map(|s| s.to_str().unwrap()));
    edgegrasp(&args)
}

fn summary_without_timings(run: &Path) -> serde_json::Value {
    let mut s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    s.as_object_mut().unwrap().remove("timing_ms");
    s
}

/// Rewrites a run's summary.json with `edit` and its manifest entry to match.
fn tamper(run: &Path, edit: impl Fn(&mut serde_json::Value)) {
    use sha2::Digest;
    let mut s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    edit(&mut s);
    let bytes = serde_json::to_vec_pretty(&s).unwrap();
    std::fs::write(run.join("summary.json"), &bytes).unwrap();
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("manifest.json")).unwrap()).unwrap();
    for f in m["files"].as_array_mut().unwrap() {
        if f["path"] == "summary.json" {
            f["bytes"] = bytes.len().into();
            f["sha256"] = format!("{:x}", sha2::Sha256::digest(&bytes)).into();
        }
    }
    std::fs::write(run.join("manifest.json"), serde_json::to_vec(&m).unwrap()).unwrap();
}

#[test]
fn three_shards_merge_into_the_single_run_and_bad_sets_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let suite = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/smoke.toml");
    let single = dir.path().join("single");
    eval(&suite, &single, None);
    let shards: Vec<PathBuf> = (0..3)
        .map(|k| dir.path().join(format!("shard{k}")))
        .collect();
    for (k, s) in shards.iter().enumerate() {
        eval(&suite, s, Some(&format!("{k}/3")));
    }
    let merged = dir.path().join("merged");
    let (code, err) = merge(&merged, &[&shards[2], &shards[0], &shards[1]]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read(single.join("candidates.csv")).unwrap(),
        std::fs::read(merged.join("candidates.csv")).unwrap()
    );
    assert_eq!(
        summary_without_timings(&single),
        summary_without_timings(&merged)
    );
    // The merged run passes the nightly gate against a baseline of the single run.
    let baseline = dir.path().join("baseline.json");
    std::fs::copy(single.join("summary.json"), &baseline).unwrap();
    let gate = |run: &Path| {
        edgegrasp(&[
            "nightly",
            "--suite",
            suite.to_str().unwrap(),
            "--baseline",
            baseline.to_str().unwrap(),
            "--from-run",
            run.to_str().unwrap(),
        ])
    };
    let (code, err) = gate(&merged);
    assert_eq!(code, 0, "{err}");
    assert!(merged.join("comparison.md").exists());
    let (code, err) = gate(&shards[0]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("merge the shards first"), "{err}");
    // A run whose trials stepped otherwise than the baseline's is not gated against it.
    let stepped = dir.path().join("stepped");
    let (code, err) = merge(&stepped, &[&shards[0], &shards[1], &shards[2]]);
    assert_eq!(code, 0, "{err}");
    tamper(&stepped, |s| s["trial_timestep_s"] = 0.004.into());
    let (code, err) = gate(&stepped);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("outcomes move with the time step"), "{err}");
    // Each shard holds its own scenes only.
    let held = |s: &Path| summary_without_timings(s)["scenes"].as_u64().unwrap();
    assert_eq!(shards.iter().map(|s| held(s)).sum::<u64>(), 3);

    let refused = |shards: &[&PathBuf], why: &str| {
        let (code, err) = merge(&dir.path().join("refused"), shards);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(why), "expected '{why}' in: {err}");
        assert!(!dir.path().join("refused").exists());
    };
    refused(&[&shards[0], &shards[1]], "shards missing: 2/3");
    refused(
        &[&shards[0], &shards[1], &shards[1], &shards[2]],
        "given twice",
    );
    // A shard of other suite content (the same suite name, one more comment line).
    let other = dir.path().join("other.toml");
    std::fs::write(
        &other,
        std::fs::read_to_string(&suite).unwrap() + "# changed\n",
    )
    .unwrap();
    let foreign = dir.path().join("foreign1");
    eval(&other, &foreign, Some("1/3"));
    refused(&[&shards[0], &foreign, &shards[2]], "suite content differs");
    // A shard whose trials stepped 1 ms apart is of another run; a step
    // that is no time step is refused before anything is written.
    let finer = dir.path().join("finer0");
    let with_step = |out: &Path, step: &str, engine: &str| {
        let (suite, out) = (suite.to_str().unwrap(), out.to_str().unwrap());
        let step = format!("--timestep={step}");
        edgegrasp(&[
            "eval", "--suite", suite, "--out", out, "--shard", "0/3", "--engine", engine, &step,
        ])
    };
    let (code, err) = with_step(&finer, "0.001", "mujoco");
    assert_eq!(code, 0, "{err}");
    assert_eq!(summary_without_timings(&finer)["trial_timestep_s"], 0.001);
    let report = std::fs::read_to_string(finer.join("report.md")).unwrap();
    assert!(report.contains("MuJoCo trials (1 ms steps)"), "{report}");
    refused(&[&finer, &shards[1], &shards[2]], "trial time step");
    for bad in ["0", "-0.002", "0.05", "nan"] {
        let out = dir.path().join("bad_step");
        let (code, err) = with_step(&out, bad, "mujoco");
        assert_eq!(code, 2, "--timestep {bad}: {err}");
        assert!(err.contains("--timestep must be"), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!out.exists());
    }
    let out = dir.path().join("rapier_step");
    let (code, err) = with_step(&out, "0.001", "rapier");
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--engine rapier steps its own"), "{err}");
    assert!(!out.exists());
    // A shard written by another edgegrasp version.
    tamper(&shards[1], |s| s["version"] = "0.0.1".into());
    refused(
        &[&shards[0], &shards[1], &shards[2]],
        "binary version differs",
    );
    // A run that is no shard.
    refused(&[&single], "not a shard");
}

#[test]
fn a_killed_run_resumes_with_only_its_unfinished_scenes() {
    let dir = tempfile::tempdir().unwrap();
    let suite = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/smoke.toml");
    let whole = dir.path().join("whole");
    eval(&suite, &whole, None);
    let run = dir.path().join("run");
    let args = |extra: &[&str]| {
        let mut a = vec![
            "eval".to_string(),
            "--suite".into(),
            suite.to_str().unwrap().into(),
            "--out".into(),
            run.to_str().unwrap().into(),
            "--jobs".into(),
            "1".into(),
        ];
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    // Killed (the fault-injection exit) once one scene is checkpointed.
    let o = Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
        .args(args(&[]))
        .env("EDGEGRASP_TEST_ABORT_AFTER_SCENES", "1")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(9));
    assert!(!run.exists(), "a killed run published a folder");
    // Resuming with another configuration is refused.
    let o = Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
        .args(args(&["--resume", "--engine", "both"]))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("another run"));
    // The refusal left the checkpoint as it was: the same run resumes.
    let o = Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
        .args(args(&["--resume"]))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("resuming: 1 of 3 scenes finished before, running 2"),
        "{out}"
    );
    assert_eq!(
        std::fs::read(whole.join("candidates.csv")).unwrap(),
        std::fs::read(run.join("candidates.csv")).unwrap()
    );
    assert_eq!(
        summary_without_timings(&whole),
        summary_without_timings(&run)
    );
    let leftovers: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("checkpoint") || n.contains("staging"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn clutter_removal_shards_merge_into_the_single_run() {
    let dir = tempfile::tempdir().unwrap();
    let suite = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/clear_smoke.toml");
    let clear = |out: &Path, shard: Option<&str>| run("clear", &suite, out, shard);
    let single = dir.path().join("single");
    clear(&single, None);
    let shards: Vec<PathBuf> = (0..2)
        .map(|k| dir.path().join(format!("shard{k}")))
        .collect();
    for (k, s) in shards.iter().enumerate() {
        clear(s, Some(&format!("{k}/2")));
    }
    let merged = dir.path().join("merged");
    let (code, err) = merge(&merged, &[&shards[1], &shards[0]]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read(single.join("rounds.csv")).unwrap(),
        std::fs::read(merged.join("rounds.csv")).unwrap()
    );
    assert_eq!(
        summary_without_timings(&single),
        summary_without_timings(&merged)
    );
    assert!(
        merged.join("rounds/round_0.png").exists() && merged.join("rounds/round_1.png").exists()
    );
    let (code, err) = merge(&dir.path().join("refused"), &[&shards[0]]);
    assert_eq!(code, 2);
    assert!(err.contains("shards missing: 1/2"), "{err}");
}
