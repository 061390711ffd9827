//! The nightly gate on the smoke suite: against its own fresh baseline it
//! passes; a run 20 points below its baseline on a metric with plenty of
//! samples fails and names the metric; 20 points below on a metric with only
//! three samples passes, because that drop is not significant.

use std::path::Path;
use std::process::Command;

const SMOKE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/smoke.toml");

fn nightly(
    baseline: &std::path::Path,
    out: &std::path::Path,
    write: bool,
) -> (i32, String, String) {
    let mut args = vec![
        "nightly",
        "--suite",
        SMOKE,
        "--baseline",
        baseline.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    if write {
        args.push("--write-baseline");
    }
    edgegrasp(&args)
}

/// Runs the binary: (exit code, stdout, stderr).
fn edgegrasp<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

/// `summary` with `group.metric` at `rate`, as if measured on `n` samples (k
/// of n with its own Wilson interval), and without per-scene counts, so that
/// the gate falls back to its unpaired test (a changed rate with the old
/// counts would be refused as inconsistent).
fn with_rate(
    summary: &serde_json::Value,
    (group, metric): (&str, &str),
    rate: f64,
    n: u64,
) -> serde_json::Value {
    let mut s = summary.clone();
    let k = (rate.clamp(0.0, 1.0) * n as f64).round() as u64;
    s[group][metric] = serde_json::to_value(edgegrasp::eval::metrics::wilson(k, n)).unwrap();
    s.as_object_mut().unwrap().remove("per_scene");
    s
}

/// A copy of the run `from` at `to` with `summary` as its summary.json,
/// published with its manifest (so that `--from-run` trusts it).
fn run_with_summary(from: &Path, to: &Path, summary: &serde_json::Value) {
    fn copy(from: &Path, to: &Path) {
        std::fs::create_dir_all(to).unwrap();
        for entry in std::fs::read_dir(from).unwrap() {
            let entry = entry.unwrap();
            let target = to.join(entry.file_name());
            if entry.file_type().unwrap().is_dir() {
                copy(&entry.path(), &target);
            } else {
                std::fs::copy(entry.path(), target).unwrap();
            }
        }
    }
    copy(from, to);
    let mut run = edgegrasp::eval::rundir::RunDir::extend(to).unwrap();
    run.write("summary.json", &serde_json::to_vec_pretty(summary).unwrap())
        .unwrap();
    run.publish().unwrap();
}

#[test]
fn gate_passes_itself_fails_a_significant_drop_and_ignores_noise() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("baseline.json");
    let (code, _, err) = nightly(&base, &dir.path().join("first"), true);
    assert_eq!(code, 0, "{err}");
    let same = dir.path().join("same");
    let (code, out, err) = nightly(&base, &same, false);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("| precision.stage1 |") && same.join("comparison.md").exists());

    // A drop is made on the run's side (the smoke suite's rates may stand at
    // 100 %, with no room above them for a higher baseline): the baseline
    // keeps its rate and the run loses 20 points, both as if measured on n
    // samples, and `--from-run` gates the run.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&base).unwrap()).unwrap();
    let gate_drop = |metric: (&str, &str), n: Option<u64>| {
        let r = &summary[metric.0][metric.1];
        let (rate, n) = (
            r["rate"].as_f64().unwrap(),
            n.unwrap_or(r["n"].as_u64().unwrap()),
        );
        assert!(rate >= 0.2, "{metric:?} at {rate} has no room for the drop");
        let name = format!("{}_{}", metric.0, metric.1);
        let baseline = dir.path().join(format!("{name}_baseline.json"));
        std::fs::write(
            &baseline,
            serde_json::to_vec(&with_rate(&summary, metric, rate, n)).unwrap(),
        )
        .unwrap();
        let run = dir.path().join(format!("{name}_run"));
        run_with_summary(&same, &run, &with_rate(&summary, metric, rate - 0.2, n));
        edgegrasp(&[
            "nightly",
            "--suite",
            SMOKE,
            "--baseline",
            baseline.to_str().unwrap(),
            "--from-run",
            run.to_str().unwrap(),
        ])
    };
    // Success over every hypothesis (the rate over the most samples), down
    // 20 points on 1000 of them each side: a regression.
    let (code, out, err) = gate_drop(("success", "all"), Some(1000));
    assert_eq!(code, 1, "{out}{err}");
    assert!(
        err.contains("success.all") && out.contains("REGRESSION"),
        "{out}{err}"
    );
    // success@1 has one sample per frame: three here.
    assert_eq!(summary["success"]["at1"]["n"], 3);
    let (code, out, err) = gate_drop(("success", "at1"), None);
    assert_eq!(
        code, 0,
        "a 20-point drop on 3 samples is not significant: {out}{err}"
    );
}

/// The nightly run with the smoke suite and the clutter-removal smoke rounds.
fn nightly_with_clear(
    dir: &std::path::Path,
    out: &str,
    write: bool,
    clear_base: &std::path::Path,
) -> (i32, String, String) {
    let mut args = vec![
        "nightly".to_string(),
        "--suite".into(),
        SMOKE.into(),
        "--baseline".into(),
        dir.join("baseline.json").to_str().unwrap().into(),
        "--out".into(),
        dir.join(out).to_str().unwrap().into(),
        "--clear".into(),
        concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/clear_smoke.toml").into(),
        "--clear-baseline".into(),
        clear_base.to_str().unwrap().into(),
    ];
    if write {
        args.push("--write-baseline".into());
    }
    edgegrasp(&args)
}

#[test]
fn the_clutter_removal_section_gates_gsr_and_dr() {
    let dir = tempfile::tempdir().unwrap();
    let clear_base = dir.path().join("baseline_clear.json");
    let (code, _, err) = nightly_with_clear(dir.path(), "first", true, &clear_base);
    assert_eq!(code, 0, "{err}");
    assert!(dir.path().join("first/clear/rounds.csv").exists());
    let (code, out, err) = nightly_with_clear(dir.path(), "same", false, &clear_base);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("| clear.gsr |") && out.contains("| clear.dr |"),
        "{out}"
    );
    // Rounds pair with rounds: the identical re-run's GSR and DR have p = 1.
    let same: Vec<serde_json::Value> = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("same/comparison.json")).unwrap(),
    )
    .unwrap();
    for r in same
        .iter()
        .filter(|r| r["metric"].as_str().unwrap().starts_with("clear."))
    {
        assert_eq!(
            (&r["test"], &r["p"]),
            (&"permutation".into(), &1.0.into()),
            "{r}"
        );
    }

    // Against a baseline that cleared every object of 1000 placed, a run
    // that cleared half of its objects is a significant DR drop. (The
    // smoke rounds now clear every object they place, so the run is today's
    // with its DR halved; rounds of their own the baseline has not: the
    // unpaired test decides.)
    let mut s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&clear_base).unwrap()).unwrap();
    s["dr"] = serde_json::to_value(edgegrasp::eval::metrics::wilson(1000, 1000)).unwrap();
    s.as_object_mut().unwrap().remove("per_round");
    let high = dir.path().join("high.json");
    std::fs::write(&high, serde_json::to_vec(&s).unwrap()).unwrap();
    let baseline = edgegrasp::eval::nightly::read_clear_baseline(&high).unwrap();
    let mut now =
        edgegrasp::eval::nightly::read_clear_baseline(&dir.path().join("same/clear/summary.json"))
            .unwrap();
    let placed = now.dr.n;
    now.dr = edgegrasp::eval::metrics::wilson(placed / 2, placed);
    let rows = edgegrasp::eval::nightly::compare_clear(&baseline, &now, &high).unwrap();
    let dr = rows.iter().find(|r| r.metric == "clear.dr").unwrap();
    assert!(dr.regressed, "{dr:?}");
    // Today's run as it is does not regress against its own baseline.
    let today = edgegrasp::eval::nightly::read_clear_baseline(&clear_base).unwrap();
    let rows = edgegrasp::eval::nightly::compare_clear(&today, &today, &clear_base).unwrap();
    assert!(rows.iter().all(|r| !r.regressed), "{rows:?}");

    // A clutter-removal baseline of other rounds is refused before anything runs.
    s["suite_sha256"] = "0".repeat(64).into();
    std::fs::write(&high, serde_json::to_vec(&s).unwrap()).unwrap();
    let (code, _, err) = nightly_with_clear(dir.path(), "other", false, &high);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("high.json") && err.contains("clear_smoke"),
        "{err}"
    );
    assert!(!dir.path().join("other").exists());
}

/// `make nightly` gates against baselines in the repository: both are there
/// in a fresh clone, recorded on the suites it runs (their content hashes)
/// with today's default detector configuration, so the gate compares like
/// with like instead of refusing or comparing another detector.
#[test]
fn the_committed_baselines_are_of_the_suites_and_detector_make_nightly_runs() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let makefile = std::fs::read_to_string(root.join("Makefile")).unwrap();
    let config = edgegrasp::eval::run::EvalConfig::default().detector_config_sha256();
    for (baseline, suite) in [
        ("results/baseline.json", "scenes/nightly.toml"),
        ("results/baseline_clear.json", "scenes/clear_nightly.toml"),
    ] {
        assert!(
            makefile.contains(baseline),
            "make nightly does not use {baseline}"
        );
        let text = std::fs::read_to_string(root.join(baseline))
            .unwrap_or_else(|e| panic!("{baseline}: {e} (is it tracked by git?)"));
        let recorded: serde_json::Value = serde_json::from_str(&text).unwrap();
        let suite = edgegrasp::scene::Suite::from_file(&root.join(suite)).unwrap();
        assert_eq!(
            recorded["suite_sha256"],
            suite.sha256.as_str(),
            "{baseline}: not recorded on {}",
            suite.name
        );
        assert_eq!(
            recorded["detector_config_sha256"],
            config.as_str(),
            "{baseline}: recorded with another detector configuration; re-record it"
        );
    }
}

/// Paired tests see what the unpaired test cannot. On 90 single-object
/// frames, the detector with the old opening rule (4 mm clearance each side
/// of the span, so objects nearly as wide as the opening get no handle)
/// loses success@1 on those frames only: the exact McNemar test on the
/// discordant frames flags it, while the two-proportion test on the same
/// counts gives p >= 0.01. An identical re-run is
/// never flagged: every paired p is 1.
#[test]
fn the_paired_gate_flags_a_worse_detector_the_unpaired_test_misses() {
    let dir = tempfile::tempdir().unwrap();
    let suite = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/suites/gate_power.toml"
    );
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = vec!["eval", "--suite", suite, "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let (code, _, err) = edgegrasp(&args);
        assert_eq!(code, 0, "{name}: {err}");
        out
    };
    let worse_config = dir.path().join("worse.toml");
    std::fs::write(&worse_config, "opening_clearance = 0.004\n").unwrap();
    let base = run("base", &[]);
    let worse = run("worse", &["--config", worse_config.to_str().unwrap()]);
    let again = run("again", &[]);
    let baseline = base.join("summary.json");
    let gate = |run: &std::path::Path| {
        edgegrasp(&[
            "nightly",
            "--from-run",
            run.to_str().unwrap(),
            "--baseline",
            baseline.to_str().unwrap(),
            "--suite",
            suite,
        ])
    };
    let records = |run: &std::path::Path| -> Vec<serde_json::Value> {
        serde_json::from_str(&std::fs::read_to_string(run.join("comparison.json")).unwrap())
            .unwrap()
    };

    let (code, out, err) = gate(&worse);
    assert_eq!(code, 1, "{out}{err}");
    assert!(err.contains("success.at1"), "{err}");
    let at1 = records(&worse)
        .into_iter()
        .find(|r| r["metric"] == "success.at1")
        .unwrap();
    assert_eq!(at1["test"], "mcnemar");
    assert_eq!(at1["regressed"], true);
    let summary = |run: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap()
    };
    let counts = |s: &serde_json::Value| {
        let r = &s["success"]["at1"];
        let n = r["n"].as_u64().unwrap();
        ((r["rate"].as_f64().unwrap() * n as f64).round() as u64, n)
    };
    let unpaired =
        edgegrasp::eval::metrics::drop_p_value(counts(&summary(&base)), counts(&summary(&worse)));
    assert!(
        unpaired >= 0.01 && at1["p"].as_f64().unwrap() < 0.01,
        "unpaired p = {unpaired}, McNemar p = {}",
        at1["p"]
    );
    // The unpaired test needs a larger drop than the paired one.
    assert!(at1["mdd_unpaired"].as_f64().unwrap() > at1["mdd"].as_f64().unwrap());

    let (code, out, err) = gate(&again);
    assert_eq!(code, 0, "an identical re-run was flagged: {out}{err}");
    for r in records(&again) {
        assert_eq!(r["p"], 1.0, "{r}");
        assert_eq!(r["regressed"], false, "{r}");
    }
}
