//! Seed stability: the smoke suite under three seeds. The first seed's rates
//! are those of a plain `eval` of the suite (the suite's own seed comes
//! first), another seed gives other scenes (some metric moves), the spread
//! columns are the arithmetic of the per-seed rates, and a second run writes
//! the same stability.json.

mod common;

/// The binary's exit code and stderr.
fn edgegrasp(args: &[&str]) -> (i32, String) {
    let (code, _, err) = common::edgegrasp(args);
    (code, err)
}

#[test]
fn three_seeds_spread_as_their_rates_say_and_the_first_is_the_suites_own() {
    let dir = tempfile::tempdir().unwrap();
    let suite = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/smoke.toml");
    let out = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let stability = |seeds: &str, name: &str| {
        edgegrasp(&[
            "stability",
            "--suite",
            suite,
            "--seeds",
            seeds,
            "--out",
            &out(name),
        ])
    };
    let (code, err) = stability("3", "s");
    assert_eq!(code, 0, "{err}");
    let (code, err) = edgegrasp(&["eval", "--suite", suite, "--out", &out("eval")]);
    assert_eq!(code, 0, "{err}");
    let read = |path: std::path::PathBuf| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    };
    let s = read(dir.path().join("s/stability.json"));
    let summary = read(dir.path().join("eval/summary.json"));
    let metrics = s["metrics"].as_array().unwrap();
    assert_eq!(metrics.len(), 7, "{s}");
    let mut moved = false;
    for m in metrics {
        let rates: Vec<f64> = m["rates"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["rate"].as_f64().unwrap())
            .collect();
        assert_eq!(rates.len(), 3);
        let name = m["metric"].as_str().unwrap();
        let own = match name.split_once('.') {
            Some((group, key)) => &summary[group][key],
            None => &summary[name],
        };
        assert_eq!(
            m["rates"][0], *own,
            "{name}: the first seed is not the suite's own run"
        );
        let mean = rates.iter().sum::<f64>() / 3.0;
        let sd = (rates.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / 2.0).sqrt();
        assert!((m["mean"].as_f64().unwrap() - mean).abs() < 1e-12, "{name}");
        assert!(
            (m["sd_across_seeds"].as_f64().unwrap() - sd).abs() < 1e-12,
            "{name}"
        );
        moved |= sd > 0.0;
    }
    assert!(moved, "three seeds gave the same scenes: {s}");
    assert!(dir.path().join("s/stability.png").exists());

    let (code, err) = stability("3", "t");
    assert_eq!(code, 0, "{err}");
    assert_eq!(read(dir.path().join("t/stability.json")), s);

    let (code, err) = stability("1", "u");
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--seeds"), "{err}");
}
