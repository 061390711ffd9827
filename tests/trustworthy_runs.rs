//! Results a lab can rely on: the nightly gate refuses baselines of other
//! scenes and metrics it cannot compare; a run folder is one consistent set
//! even when the run is killed (SIGKILL) at any point; one run per folder;
//! every limit on what a user can ask for is refused with exit 2 and a
//! message naming the file and the key.

mod common;

use common::{crc32, edgegrasp_in};
use edgegrasp::eval::rundir;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn smoke() -> String {
    root().join("scenes/smoke.toml").display().to_string()
}

fn spawn_eval(out: &Path, env: &[(&str, &str)]) -> Child {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_edgegrasp"));
    cmd.args([
        "eval",
        "--suite",
        &smoke(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "1",
    ])
    .stdout(std::process::Stdio::null())
    .stderr(std::process::Stdio::null());
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.spawn().unwrap()
}

/// Hidden leftovers of runs into `out` (staging and old folders).
fn leftovers(out: &Path) -> Vec<String> {
    let name = out.file_name().unwrap().to_str().unwrap();
    std::fs::read_dir(out.parent().unwrap())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|f| {
            f.starts_with(&format!(".{name}.staging-")) || f.starts_with(&format!(".{name}.old-"))
        })
        .collect()
}

/// The folder is a complete set (its manifest matches every file) or absent.
fn assert_complete_or_absent(out: &Path, when: &str) {
    if out.exists() {
        let m = rundir::verify(out).unwrap_or_else(|e| panic!("{when}: not a complete set: {e}"));
        for f in [
            "candidates.csv",
            "summary.json",
            "report.md",
            "plots/stages.png",
        ] {
            assert!(
                m.files.iter().any(|e| e.path == f),
                "{when}: manifest lacks {f}"
            );
        }
        let listed = m.files.len() + 1;
        // The stale picture the test itself planted is the only file allowed besides.
        let on_disk = walk(out)
            .iter()
            .filter(|p| !p.ends_with("scenes/scene_9_overlay.png"))
            .count();
        assert_eq!(
            on_disk, listed,
            "{when}: files on disk that the manifest does not list"
        );
    }
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn a_killed_run_leaves_the_previous_set_or_none_and_the_next_run_cleans_up() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let t = Instant::now();
    assert!(spawn_eval(&out, &[]).wait().unwrap().success());
    let full = t.elapsed();
    assert_complete_or_absent(&out, "after a complete run");
    // A stale picture of an earlier, larger run: gone after the next run.
    let stale = out.join("scenes/scene_9_overlay.png");
    std::fs::write(&stale, b"stale").unwrap();

    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for k in 0..6 {
        let at = full.mul_f64((rng.next_u64() % 1000) as f64 / 1000.0 * 1.1);
        let mut child = spawn_eval(&out, &[]);
        std::thread::sleep(at);
        let _ = child.kill();
        child.wait().unwrap();
        assert_complete_or_absent(&out, &format!("kill {k} at {at:?}"));
    }
    // Killed between the two renames of the publish: no set, never a mix.
    let mut child = spawn_eval(&out, &[("EDGEGRASP_TEST_PUBLISH_PAUSE_MS", "60000")]);
    let deadline = Instant::now() + Duration::from_secs(120);
    while out.exists() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!out.exists(), "the run did not reach its publish in time");
    assert!(
        !leftovers(&out).is_empty(),
        "the killed publish left its folders aside"
    );

    assert!(spawn_eval(&out, &[]).wait().unwrap().success());
    assert_complete_or_absent(&out, "after the next complete run");
    assert!(out.exists() && !stale.exists(), "a stale picture survived");
    assert_eq!(
        leftovers(&out),
        Vec::<String>::new(),
        "stray staging folders"
    );
}

#[test]
fn a_second_run_into_a_locked_folder_exits_2_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut first = spawn_eval(&out, &[("EDGEGRASP_TEST_PUBLISH_PAUSE_MS", "60000")]);
    let deadline = Instant::now() + Duration::from_secs(60);
    while leftovers(&out).is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(10));
    }
    let t = Instant::now();
    let (code, _, err) = edgegrasp_in(&["eval", "--suite", &smoke(), "--out", "run"], dir.path());
    let waited = t.elapsed();
    first.kill().unwrap();
    first.wait().unwrap();
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("locked") && err.contains("run"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        waited < Duration::from_secs(30),
        "it waited for the lock: {waited:?}"
    );
    // A folder that is not an edgegrasp run is never replaced.
    std::fs::create_dir(dir.path().join("mine")).unwrap();
    std::fs::write(dir.path().join("mine/notes.txt"), b"keep").unwrap();
    let (code, _, err) = edgegrasp_in(&["eval", "--suite", &smoke(), "--out", "mine"], dir.path());
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not an edgegrasp run folder"), "{err}");
    assert!(dir.path().join("mine/notes.txt").exists());
}

fn nightly(dir: &Path, baseline: &Path, suite: &str, out: &str) -> (i32, String, String) {
    edgegrasp_in(
        &[
            "nightly",
            "--baseline",
            baseline.to_str().unwrap(),
            "--suite",
            suite,
            "--out",
            out,
        ],
        dir,
    )
}

#[test]
fn the_gate_refuses_other_scenes_and_baselines_it_cannot_compare() {
    let dir = tempfile::tempdir().unwrap();
    let committed = root().join("results/baseline.json");
    // The committed baseline is the nightly suite's: not smoke's scenes.
    let (code, _, err) = nightly(dir.path(), &committed, &smoke(), "n0");
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("baseline.json")
            && err.contains("smoke.toml")
            && err.contains("not the same scenes"),
        "{err}"
    );
    assert!(!dir.path().join("n0").exists(), "it ran before refusing");
    // The same suite name with other content is other scenes too.
    let text = std::fs::read_to_string(root().join("scenes/nightly.toml")).unwrap();
    let edited = dir.path().join("nightly.toml");
    std::fs::write(&edited, text.replace("seed = ", "seed = 1")).unwrap();
    let (code, _, err) = nightly(dir.path(), &committed, edited.to_str().unwrap(), "n1");
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not the same scenes"), "{err}");

    let base: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&committed).unwrap()).unwrap();
    let nightly_suite = root().join("scenes/nightly.toml").display().to_string();
    let edit = |name: &str, f: &dyn Fn(&mut serde_json::Value)| {
        let mut b = base.clone();
        f(&mut b);
        let p = dir.path().join(name);
        std::fs::write(&p, serde_json::to_vec(&b).unwrap()).unwrap();
        p
    };
    type Edit<'a> = &'a dyn Fn(&mut serde_json::Value);
    let cases: [(&str, Edit, &str); 5] = [
        (
            "removed.json",
            &|b| {
                b["precision"].as_object_mut().unwrap().remove("stage2");
            },
            "precision.stage2",
        ),
        (
            "extra.json",
            &|b| {
                b["success"]["at9"] = b["success"]["at5"].clone();
            },
            "success.at9",
        ),
        (
            "above_one.json",
            &|b| b["success"]["all"]["rate"] = serde_json::json!(1.5),
            "success.all",
        ),
        (
            "no_samples.json",
            &|b| b["precision"]["stage3"]["n"] = serde_json::json!(0),
            "precision.stage3",
        ),
        (
            // A paired test on counts that are not the rate's would gate something else.
            "per_scene.json",
            &|b| b["per_scene"]["counts"]["success.at1"][0][0] = serde_json::json!(7),
            "success.at1",
        ),
    ];
    for (name, f, metric) in cases {
        let (code, _, err) = nightly(dir.path(), &edit(name, f), &nightly_suite, "n2");
        assert_eq!(code, 2, "{name}: {err}");
        assert!(err.contains(metric) && err.contains(name), "{name}: {err}");
        assert!(
            !dir.path().join("n2").exists(),
            "{name}: it ran before refusing"
        );
    }
}

fn suite_with(dir: &Path, name: &str, group: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, format!("name = \"t\"\nseed = 1\n[[groups]]\n{group}\n")).unwrap();
    p.display().to_string()
}

fn assert_refused(args: &[&str], dir: &Path, needles: &[&str]) {
    let (code, out, err) = edgegrasp_in(args, dir);
    assert_eq!(code, 2, "{args:?}: {out}{err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: message lacks '{n}': {err}");
    }
    assert_eq!(
        err.trim().lines().count(),
        1,
        "{args:?}: not one line: {err}"
    );
    assert!(
        !err.contains("panicked") && !err.contains("backtrace"),
        "{err}"
    );
}

#[test]
fn every_limit_is_refused_with_exit_2_naming_the_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let single = "mode = \"single\"\nobjects = 1\nobject_set = [\"battery\"]";
    // --jobs
    for jobs in ["0", "100000"] {
        assert_refused(
            &["eval", "--suite", &smoke(), "--out", "o", "--jobs", jobs],
            d,
            &["--jobs"],
        );
    }
    // Suite sizes: too many scenes (no allocation before the check), too many objects.
    for (k, scenes) in ["200000", "18446744073709551615"].iter().enumerate() {
        let s = suite_with(
            d,
            &format!("scenes{k}.toml"),
            &format!("{single}\nscenes = {scenes}"),
        );
        assert_refused(
            &["eval", "--suite", &s, "--out", "o"],
            d,
            &[&s, "groups[0].scenes"],
        );
    }
    let s = suite_with(
        d,
        "objects.toml",
        "mode = \"pile\"\nobjects = 100\nobject_set = [\"primitives\"]",
    );
    assert_refused(
        &["scene", "--suite", &s, "--index", "0", "--out", "o"],
        d,
        &[&s, "groups[0].objects"],
    );
    // Noise parameters: NaN and negative.
    for (k, noise) in [
        "depth = { model = \"gaussian\", sigma = nan }",
        "depth = { model = \"gaussian\", sigma = -1.0 }",
        "depth = { model = \"realsense\", sigma_at_1m = inf }",
        "depth = { model = \"none\" }, color_sigma = -3.0",
    ]
    .iter()
    .enumerate()
    {
        let s = suite_with(
            d,
            &format!("noise{k}.toml"),
            &format!("{single}\nnoise = {{ {noise} }}"),
        );
        assert_refused(
            &["scene", "--suite", &s, "--index", "0", "--out", "o"],
            d,
            &[&s, "groups[0].noise."],
        );
    }
    // A scene.json whose camera has fovy 0 or NaN.
    let s = suite_with(d, "one.toml", single);
    let (code, _, err) = edgegrasp_in(&["scene", "--suite", &s, "--index", "0", "--out", "sc"], d);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(d.join("sc/scene.json")).unwrap();
    let mut scene: serde_json::Value = serde_json::from_str(&text).unwrap();
    for (k, fovy) in [serde_json::json!(0.0), serde_json::json!(null)]
        .into_iter()
        .enumerate()
    {
        scene["camera"]["fovy_deg"] = fovy;
        let p = d.join(format!("fovy{k}.json"));
        std::fs::write(&p, serde_json::to_vec(&scene).unwrap()).unwrap();
        assert_refused(
            &["render", "--scene", p.to_str().unwrap(), "--out", "r"],
            d,
            &[p.to_str().unwrap(), "fovy_deg"],
        );
    }
    // A PNG whose header claims 7000 x 7000 pixels: refused from the header.
    let mut png = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR".to_vec();
    png.extend_from_slice(&7000u32.to_be_bytes());
    png.extend_from_slice(&7000u32.to_be_bytes());
    png.extend_from_slice(&[8, 2, 0, 0, 0]);
    let crc = crc32(&png[12..]);
    png.extend_from_slice(&crc.to_be_bytes());
    std::fs::write(d.join("huge.png"), &png).unwrap();
    let cam = r#"{"fx": 500, "fy": 500, "cx": 320, "cy": 240, "width": 640, "height": 480}"#;
    std::fs::write(d.join("camera.json"), cam).unwrap();
    let detect_huge = |camera: &str, needles: &[&str]| {
        let args = [
            "detect", "--color", "huge.png", "--depth", "huge.png", "--camera", camera, "--out",
            "o",
        ];
        assert_refused(&args, d, needles);
    };
    let t = Instant::now();
    detect_huge("camera.json", &["huge.png", "7000x7000", "limit"]);
    assert!(
        t.elapsed() < Duration::from_secs(20),
        "decoded before refusing"
    );
    // Non-integer width in camera.json.
    std::fs::write(d.join("half.json"), cam.replace("640", "640.5")).unwrap();
    detect_huge("half.json", &["half.json", "'width'"]);
    // A PCD whose binary payload holds one point fewer or more than its header.
    let header = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 2\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA binary\n";
    for (k, points) in [3usize, 5].iter().enumerate() {
        let mut bytes = header.as_bytes().to_vec();
        for _ in 0..*points {
            for v in [0.1f32, 0.1, 1.0] {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
        let name = format!("points{k}.pcd");
        std::fs::write(d.join(&name), bytes).unwrap();
        assert_refused(
            &["detect", "--pcd", &name, "--out", "o"],
            d,
            &[&name, "4 points"],
        );
    }
    assert!(!d.join("o").exists(), "a refused command wrote output");
}

#[test]
fn argument_errors_name_what_is_missing_and_negative_numbers_parse() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    assert_refused(
        &[
            "detect", "--color", "c.png", "--camera", "k.json", "--out", "o",
        ],
        d,
        &["--depth"],
    );
    assert_refused(
        &[
            "detect", "--color", "c.png", "--depth", "d.png", "--out", "o",
        ],
        d,
        &["--camera"],
    );
    // A negative scale is a value (refused as a value), not an unknown flag.
    let frame = root().join("tests/data/real/ucn");
    let (code, _, err) = edgegrasp_in(
        &[
            "detect",
            "--color",
            frame.join("000000-color.png").to_str().unwrap(),
            "--depth",
            frame.join("000000-depth.png").to_str().unwrap(),
            "--camera",
            frame.join("camera_params.json").to_str().unwrap(),
            "--depth-scale",
            "-0.001",
            "--out",
            "o",
        ],
        d,
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("depth scale must be positive, got -0.001"),
        "{err}"
    );
}
