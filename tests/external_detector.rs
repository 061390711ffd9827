//! Bring your own detector: the protocol with the two example detectors and
//! with broken ones, and offline grasps against the same detector live.

mod common;
use common::edgegrasp;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("edgegrasp-test-ext-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn summary(run: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap()
}

fn rows(run: &Path) -> Vec<csv::StringRecord> {
    let mut r = csv::Reader::from_path(run.join("candidates.csv")).unwrap();
    r.records().map(|x| x.unwrap()).collect()
}

/// The Rust example, built for this test (`cargo test` builds examples as
/// test harnesses, not as the programs they are).
fn rust_example() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("target"),
        PathBuf::from,
    );
    let status = std::process::Command::new(env!("CARGO"))
        .args([
            "build",
            "--quiet",
            "--profile",
            "test",
            "--example",
            "topdown_detector",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .status()
        .unwrap();
    assert!(
        status.success(),
        "cargo build --example topdown_detector failed"
    );
    target.join("debug/examples/topdown_detector")
}

fn eval_with(cmd: &str, name: &str, out: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec![
        "eval",
        "--suite",
        "scenes/smoke.toml",
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "1",
        "--detector",
        "external",
        "--detector-cmd",
        cmd,
        "--detector-name",
        name,
    ];
    args.extend_from_slice(extra);
    edgegrasp(&args)
}

#[test]
fn the_python_example_is_evaluated_like_a_built_in_detector_and_reproducibly() {
    let (a, b) = (tmp("py-a"), tmp("py-b"));
    for out in [&a, &b] {
        let (code, stdout, stderr) = eval_with(
            "python3 examples/topdown_detector.py",
            "topdown_py",
            out,
            &[],
        );
        assert_eq!(code, 0, "{stdout}\n{stderr}");
    }
    let rows = rows(&a);
    assert!(rows.len() >= 3, "one grasp a blob at least: {rows:?}");
    let header = csv::Reader::from_path(a.join("candidates.csv"))
        .unwrap()
        .headers()
        .unwrap()
        .clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for r in &rows {
        assert_eq!(&r[col("detector")], "topdown_py");
        assert!(["0", "1"].contains(&&r[col("label")]), "{r:?}");
        assert!(!r[col("outcome")].is_empty(), "{r:?}");
    }
    // The example takes the lone toothpaste box of scene 0 from the top, as its label says.
    let scene0: Vec<&csv::StringRecord> = rows
        .iter()
        .filter(|r| &r[0] == "0" && &r[col("rank")] == "1")
        .collect();
    assert_eq!(&scene0[0][col("object")], "toothpaste_box");
    assert_eq!(&scene0[0][col("outcome")], "success");
    let s = summary(&a);
    assert_eq!(s["detector"], "external");
    assert_eq!(s["detector_name"], "topdown_py");
    assert!(s.get("detector_errors").is_none(), "{s}");
    assert_eq!(
        std::fs::read(a.join("candidates.csv")).unwrap(),
        std::fs::read(b.join("candidates.csv")).unwrap()
    );
    let (mut sa, mut sb) = (s, summary(&b));
    sa.as_object_mut().unwrap().remove("timing_ms");
    sb.as_object_mut().unwrap().remove("timing_ms");
    assert_eq!(sa, sb);
    for d in [a, b] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The frames a run recorded as the detector's errors: (scene, reason).
fn errors(run: &Path) -> Vec<(u64, String)> {
    summary(run)["detector_errors"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|e| {
                    (
                        e["scene"].as_u64().unwrap(),
                        e["reason"].as_str().unwrap().to_string(),
                    )
                })
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn a_detector_that_replies_garbage_or_too_late_costs_its_frames_not_the_run() {
    let out = tmp("garbage");
    let (code, stdout, stderr) = eval_with(
        "python3 tests/data/detectors/garbage.py",
        "garbage",
        &out,
        &[],
    );
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let e = errors(&out);
    assert_eq!(e.iter().map(|x| x.0).collect::<Vec<_>>(), [0, 1, 2]);
    assert!(e.iter().all(|x| x.1.contains("not valid JSON")), "{e:?}");
    // Every frame is a failed pick.
    let s = summary(&out);
    assert_eq!(s["success"]["at1"]["n"], 3);
    assert_eq!(s["success"]["at1"]["rate"], 0.0);
    let _ = std::fs::remove_dir_all(&out);

    let out = tmp("sleeper");
    let (code, stdout, stderr) = eval_with(
        "python3 tests/data/detectors/sleeper.py",
        "sleeper",
        &out,
        &["--detector-timeout", "0.5"],
    );
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let e = errors(&out);
    assert_eq!(e.iter().map(|x| x.0).collect::<Vec<_>>(), [0, 1, 2]);
    assert!(
        e.iter().all(|x| x.1.contains("no reply within 0.5 s")),
        "{e:?}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_detector_that_exits_is_restarted_once_then_the_run_stops_with_exit_3() {
    let out = tmp("exits");
    let cmd = "python3 tests/data/detectors/exits.py";
    let (code, stdout, stderr) = eval_with(cmd, "exits", &out, &[]);
    assert_eq!(code, 3, "{stdout}\n{stderr}");
    let last = stderr.lines().last().unwrap();
    assert!(
        last.contains(cmd) && last.contains("again after a restart"),
        "{stderr}"
    );
    assert!(stderr.contains("starting it again"), "{stderr}");
    // Frame 0 by the first process, frame 1 by the restarted one, frame 2 is
    // the error; the run's files are all written.
    let e = errors(&out);
    assert_eq!(e.len(), 1, "{e:?}");
    assert_eq!(e[0].0, 2);
    assert!(e[0].1.contains("exited"), "{e:?}");
    assert!(out.join("manifest.json").is_file() && out.join("report.md").is_file());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn offline_grasps_of_exported_frames_give_the_run_the_protocol_gives() {
    let exe = rust_example();
    let (frames, live, offline) = (tmp("export"), tmp("live"), tmp("offline"));
    let (code, _, stderr) = edgegrasp(&[
        "export",
        "--suite",
        "scenes/smoke.toml",
        "--out",
        frames.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    for i in 0..3 {
        for f in ["color.png", "depth.png", "depth.npy", "camera.json"] {
            assert!(frames.join(format!("frame_{i}/{f}")).is_file());
        }
    }
    // The detector answers the exported requests in their folder, as it would on another machine.
    let requests = std::fs::File::open(frames.join("requests.jsonl")).unwrap();
    let replies = std::process::Command::new(&exe)
        .current_dir(&frames)
        .stdin(requests)
        .output()
        .unwrap();
    assert!(replies.status.success());
    let grasps = frames.join("grasps.jsonl");
    std::fs::write(&grasps, &replies.stdout).unwrap();
    let offline_eval = || {
        edgegrasp(&[
            "eval",
            "--suite",
            "scenes/smoke.toml",
            "--out",
            offline.to_str().unwrap(),
            "--grasps",
            grasps.to_str().unwrap(),
            "--detector-name",
            "topdown_rs",
        ])
    };
    let (code, _, stderr) = offline_eval();
    assert_eq!(code, 0, "{stderr}");
    let (code, _, stderr) = eval_with(exe.to_str().unwrap(), "topdown_rs", &live, &[]);
    assert_eq!(code, 0, "{stderr}");
    let csv = std::fs::read(live.join("candidates.csv")).unwrap();
    assert!(rows(&live).len() >= 3);
    assert_eq!(csv, std::fs::read(offline.join("candidates.csv")).unwrap());
    // A file that is not replies is refused, naming it.
    std::fs::write(&grasps, "{\"grasps\": []}\n").unwrap();
    let (code, _, stderr) = offline_eval();
    assert_eq!(code, 2);
    assert!(stderr.contains("grasps.jsonl: line 1"), "{stderr}");
    for d in [frames, live, offline] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn the_nightly_gate_records_and_gates_an_external_detector_and_keeps_it_apart() {
    let exe = rust_example();
    let (out, base) = (tmp("nightly"), tmp("nightly-base"));
    std::fs::create_dir_all(&base).unwrap();
    let baseline = base.join("baseline.json");
    let nightly = |extra: &[&str]| {
        let mut args = vec![
            "nightly",
            "--suite",
            "scenes/smoke.toml",
            "--out",
            out.to_str().unwrap(),
            "--baseline",
            baseline.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        edgegrasp(&args)
    };
    let mine = [
        "--detector-cmd",
        exe.to_str().unwrap(),
        "--detector-name",
        "topdown_rs",
    ];
    let (code, _, stderr) = nightly(&[&["--write-baseline"][..], &mine].concat());
    assert_eq!(code, 0, "{stderr}");
    let recorded: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&baseline).unwrap()).unwrap();
    assert_eq!(recorded["detector_name"], "topdown_rs");
    let (code, stdout, stderr) = nightly(&mine);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(stdout.contains("no significant regression"), "{stdout}");
    // The paper's detector is not gated against another detector's baseline.
    let (code, _, stderr) = nightly(&[]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("recorded with detector topdown_rs"),
        "{stderr}"
    );
    // Nor is a finished run of the same command under another name (--from-run).
    let other = tmp("nightly-other");
    let (code, _, stderr) = eval_with(exe.to_str().unwrap(), "other", &other, &[]);
    assert_eq!(code, 0, "{stderr}");
    let (code, _, stderr) = edgegrasp(&[
        "nightly",
        "--suite",
        "scenes/smoke.toml",
        "--from-run",
        other.to_str().unwrap(),
        "--baseline",
        baseline.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("recorded with detector topdown_rs, but this run is other"),
        "{stderr}"
    );
    for d in [out, base, other] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn clutter_removal_names_an_external_detector_in_its_rows_and_summary() {
    let exe = rust_example();
    let out = tmp("clear");
    let (code, _, stderr) = edgegrasp(&[
        "clear",
        "--suite",
        "scenes/clear_smoke.toml",
        "--out",
        out.to_str().unwrap(),
        "--detector-cmd",
        exe.to_str().unwrap(),
        "--detector-name",
        "topdown_rs",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let s = summary(&out);
    assert_eq!(s["detector"], "external");
    assert_eq!(s["detector_name"], "topdown_rs");
    assert!(s["attempts"].as_u64().unwrap() >= 1, "{s}");
    let mut rounds = csv::Reader::from_path(out.join("rounds.csv")).unwrap();
    let col = rounds
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == "detector")
        .unwrap();
    for r in rounds.records() {
        assert_eq!(&r.unwrap()[col], "topdown_rs");
    }
    assert!(
        std::fs::read_to_string(out.join("report.md"))
            .unwrap()
            .contains("detector topdown_rs")
    );
    let _ = std::fs::remove_dir_all(&out);
}
