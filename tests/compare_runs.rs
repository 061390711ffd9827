//! `edgegrasp compare` on two hand-written run folders gives the table one
//! computes by hand; runs of different suites are refused.

use std::process::Command;

fn rate(k: u64, n: u64) -> serde_json::Value {
    serde_json::to_value(edgegrasp::eval::metrics::wilson(k, n)).unwrap()
}

/// A summary.json with the given (k, n) for stage 1, stage 3 (and success over all hypotheses) and success@1.
fn run(
    dir: &std::path::Path,
    detector: &str,
    sha: &str,
    s1: (u64, u64),
    s3: (u64, u64),
    at1: (u64, u64),
) {
    std::fs::create_dir_all(dir).unwrap();
    let summary = serde_json::json!({
        "suite": "hand", "suite_sha256": sha, "version": "0", "detector": detector,
        "detector_config_sha256": "x", "scenes": at1.1, "frames_without_hypotheses": 0,
        "crashed": [], "candidates": s1.1,
        "precision": {"stage1": rate(s1.0, s1.1), "stage2": rate(s3.0, s3.1), "stage3": rate(s3.0, s3.1)},
        "success": {"at1": rate(at1.0, at1.1), "at5": rate(0, 0), "all": rate(s3.0, s3.1)},
        "coverage": rate(at1.1, at1.1), "outcomes": {}, "per_object": {},
        "timing_ms": {"detect": {"median": 100.0, "p95": 150.0}}
    });
    std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
}

fn compare(a: &std::path::Path, b: &std::path::Path, out: &std::path::Path) -> (i32, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
        .args([
            "compare",
            "--runs",
            a.to_str().unwrap(),
            b.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    (
        o.status.code().unwrap(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

#[test]
fn compare_gives_the_hand_computed_table() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    run(&a, "edge", "s", (80, 100), (45, 50), (18, 20));
    run(&b, "pas_platt", "s", (50, 100), (45, 50), (10, 20));
    let (code, err) = compare(&a, &b, &dir.path().join("out"));
    assert_eq!(code, 0, "{err}");
    let rows: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("out/compare.json")).unwrap(),
    )
    .unwrap();
    // Stage 1: 0.80 vs 0.50 on 100 each: pooled 0.65, se = sqrt(.65 .35 / 50)
    // = 0.06745, z = 4.448, two-sided p = 8.7e-6.
    let s1 = &rows[0];
    assert!((s1["difference"].as_f64().unwrap() - 0.30).abs() < 1e-12);
    let p = s1["p"].as_f64().unwrap();
    assert!((p - 8.7e-6).abs() < 0.3e-6, "p = {p}");
    // Clutter figures of the paper (no per-object table): 82 and 51 %.
    assert_eq!(s1["paper_a"], 82);
    assert_eq!(s1["paper_b"], 51);
    // Stage 3: equal rates, p = 1.
    assert_eq!(rows[1]["p"].as_f64().unwrap(), 1.0);
    assert_eq!(rows[1]["paper_b"], 73);
    // success@1: 18/20 vs 10/20: pooled 0.7, se = 0.1449, z = 2.760, p = 0.00578.
    let p1 = rows[2]["p"].as_f64().unwrap();
    assert!((p1 - 0.00578).abs() < 0.0001, "p = {p1}");
    // Success over every hypothesis: 45/50 each.
    assert_eq!(rows[3]["metric"], "success, all hypotheses");
    assert_eq!(rows[3]["p"].as_f64().unwrap(), 1.0);
    assert_eq!(rows[3]["a"]["n"], 50);
    let md = std::fs::read_to_string(dir.path().join("out/compare.md")).unwrap();
    assert!(
        md.contains("| precision, hypotheses (stage 1) | 80.0 %") && md.contains("+30.0 pts"),
        "{md}"
    );
    // The plot: both runs' bars (A blue, B red, mixed with white at 0.6).
    let png = image::open(dir.path().join("out/compare.png"))
        .unwrap()
        .into_rgb8();
    assert_eq!(png.dimensions(), (800, 500));
    let count = |want: [u8; 3]| png.pixels().filter(|p| p.0 == want).count();
    assert!(count([102, 102, 255]) > 1000 && count([255, 102, 102]) > 1000);

    // Another suite's run: refused, naming the file.
    let c = dir.path().join("c");
    run(&c, "pas_platt", "t", (50, 100), (45, 50), (10, 20));
    let (code, err) = compare(&a, &c, &dir.path().join("out2"));
    assert_eq!(code, 2);
    assert!(
        err.contains("c/summary.json") && err.contains("different suites"),
        "{err}"
    );
    assert!(!dir.path().join("out2").exists());
}
