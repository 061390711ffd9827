//! `edgegrasp detect` end to end: a rendered frame in, `handles.json`,
//! `timings.json`, `overlay.png` and the debug panels out; bad input gives
//! exit code 2 and one line naming the file, and writes nothing.

mod common;

use std::path::Path;

fn edgegrasp(args: &[&str], cwd: &Path) -> (i32, String, String) {
    common::edgegrasp_in(args, cwd)
}

#[test]
fn detect_writes_handles_timings_and_pictures() {
    let dir = tempfile::tempdir().unwrap();
    let body = r#"<body pos="0 0 .015" euler="0 0 30"><geom type="box" size=".07 .025 .015" rgba=".8 .2 .1 1"/></body>"#;
    let cam = common::camera_looking_down([0.0, 0.0, 0.03], 0.6, 10.0);
    std::fs::write(
        dir.path().join("scene.xml"),
        common::world(640, 480, body, &cam.xml("cam")),
    )
    .unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let gripper = format!("{root}/gripper_models/franka_hand.toml");
    let (code, _, err) = edgegrasp(
        &[
            "render",
            "--mjcf",
            "scene.xml",
            "--camera",
            "cam",
            "--out",
            "frame",
        ],
        dir.path(),
    );
    assert_eq!(code, 0, "{err}");
    let detect = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "detect",
            "--color",
            "frame/color.png",
            "--depth",
            "frame/depth.png",
        ];
        args.extend([
            "--camera",
            "frame/camera.json",
            "--gripper",
            &gripper,
            "--out",
            out,
        ]);
        args.extend(extra);
        edgegrasp(&args, dir.path())
    };
    let (code, stdout, err) = detect("det", &["--debug", "det/debug"]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("valid handles"), "{stdout}");

    let handles: Vec<serde_json::Value> =
        serde_json::from_slice(&std::fs::read(dir.path().join("det/handles.json")).unwrap())
            .unwrap();
    assert!(!handles.is_empty());
    let first = &handles[0];
    assert_eq!(first["rank"], 1);
    for key in [
        "cost", "center", "approach", "closing", "finger", "width", "features", "lines", "stage",
    ] {
        assert!(first.get(key).is_some(), "handles.json entry lacks {key}");
    }
    assert_eq!(first["stage"], 3);
    let timings: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("det/timings.json")).unwrap())
            .unwrap();
    let total = timings["total_ms"].as_f64().unwrap();
    let stages: f64 = [
        "cloud_ms",
        "segments_ms",
        "gap_ms",
        "edges_ms",
        "boundary_ms",
        "occlusion_ms",
        "cost_ms",
    ]
    .iter()
    .map(|k| timings[k].as_f64().unwrap())
    .sum();
    assert!(
        stages <= total + 1e-6 && stages > 0.5 * total,
        "stages {stages} ms of {total} ms"
    );
    assert_eq!(timings["valid_points"], 640 * 480);
    for png in [
        "overlay.png",
        "debug/segments.png",
        "debug/canny.png",
        "debug/depth_edges.png",
        "debug/lines.png",
        "debug/occlusion.png",
    ] {
        let img = image::open(dir.path().join("det").join(png)).unwrap();
        assert_eq!((img.width(), img.height()), (640, 480), "{png}");
    }

    // Bad input: exit 2, one line naming the culprit, nothing written.
    std::fs::write(dir.path().join("bad.toml"), "smoothness_degrees = 3\n").unwrap();
    std::fs::write(
        dir.path().join("bad.json"),
        r#"{"fx": -1, "fy": 1, "cx": 1, "cy": 1, "width": 640, "height": 480}"#,
    )
    .unwrap();
    let bad = [
        (vec!["--config", "bad.toml"], "bad.toml"),
        (vec!["--depth-scale=-1"], "depth scale"),
        (vec!["--no-such-flag"], "--no-such-flag"),
    ];
    for (extra, needle) in bad {
        let (code, _, err) = detect("never", &extra);
        assert_eq!(code, 2, "{needle}: {err}");
        assert!(
            err.trim_end().lines().count() == 1 && err.contains(needle),
            "{err}"
        );
    }
    let (code, _, err) = edgegrasp(
        &[
            "detect",
            "--color",
            "frame/color.png",
            "--depth",
            "frame/depth.png",
            "--camera",
            "bad.json",
            "--gripper",
            &gripper,
            "--out",
            "never",
        ],
        dir.path(),
    );
    assert!(
        code == 2 && err.contains("bad.json") && err.contains("fx"),
        "{err}"
    );
    let (code, _, err) = edgegrasp(
        &[
            "detect",
            "--pcd",
            "frame/color.png",
            "--gripper",
            &gripper,
            "--out",
            "never",
        ],
        dir.path(),
    );
    assert!(code == 2 && err.contains("color.png"), "{err}");
    assert!(!dir.path().join("never").exists());
}

/// `--threads` spreads one frame's work; the handles do not change.
#[test]
fn detect_on_two_threads_gives_the_same_handles_as_on_one() {
    let dir = tempfile::tempdir().unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let pcd = format!("{root}/tests/data/real/pcl/frame_20121214T142255.814212.pcd");
    let handles = |threads: &str| {
        let out = format!("out_{threads}");
        let (code, _, err) = edgegrasp(
            &["detect", "--pcd", &pcd, "--out", &out, "--threads", threads],
            dir.path(),
        );
        assert_eq!(code, 0, "{err}");
        std::fs::read_to_string(dir.path().join(out).join("handles.json")).unwrap()
    };
    let one = handles("1");
    assert!(
        one.matches("\"rank\"").count() >= 10,
        "too few hypotheses to compare"
    );
    assert_eq!(one, handles("2"));
    let (code, _, err) = edgegrasp(
        &["detect", "--pcd", &pcd, "--out", "zero", "--threads", "0"],
        dir.path(),
    );
    assert_eq!(code, 2, "{err}");
}
