//! Bad input never panics: a broken MJCF gives an `Err` carrying MuJoCo's own
//! message, a missing file names the file, and `edgegrasp render` exits 2 with
//! a one-line message in each case.

use edgegrasp::Error;
use edgegrasp::sim::mujoco::Model;
use std::process::Command;

#[test]
fn malformed_xml_reports_mujocos_parser_message() {
    let err = Model::from_xml_str("<mujoco><worldbody>")
        .err()
        .expect("must not compile");
    let Error::MuJoCo(msg) = &err else {
        panic!("wrong kind: {err:?}")
    };
    assert!(msg.contains("XML parse error"), "{msg}");
}

#[test]
fn schema_violation_reports_the_element() {
    let err = Model::from_xml_str("<mujoco><worldbody><gripper/></worldbody></mujoco>")
        .err()
        .unwrap();
    let msg = err.to_string();
    assert!(
        msg.contains("Schema violation") && msg.contains("gripper"),
        "{msg}"
    );
}

#[test]
fn invalid_values_report_the_attribute() {
    let err = Model::from_xml_str(
        r#"<mujoco><worldbody><geom type="box" size="a b c"/></worldbody></mujoco>"#,
    )
    .err()
    .unwrap();
    assert!(err.to_string().contains("size"), "{err}");
}

#[test]
fn missing_file_names_the_file() {
    let path = std::path::Path::new("/nonexistent/dir/scene.xml");
    let err = Model::from_file(path).err().unwrap();
    assert!(matches!(err, Error::Input { .. }), "{err:?}");
    assert!(
        err.to_string().contains("/nonexistent/dir/scene.xml"),
        "{err}"
    );
    assert_eq!(err.exit_code(), 2);
}

fn render(mjcf: &std::path::Path, camera: &str, out: &std::path::Path) -> (i32, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
        .args(["render", "--mjcf"])
        .arg(mjcf)
        .args(["--camera", camera, "--out"])
        .arg(out)
        .output()
        .unwrap();
    (
        output.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn cli_exits_2_with_one_line_naming_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let broken = dir.path().join("broken.xml");
    std::fs::write(
        &broken,
        "<mujoco><worldbody><body><geom type='sphere' size='-'/></body>",
    )
    .unwrap();
    let good = dir.path().join("good.xml");
    std::fs::write(
        &good,
        r#"<mujoco><worldbody><camera name="c" pos="0 0 1"/></worldbody></mujoco>"#,
    )
    .unwrap();
    let missing = dir.path().join("missing.xml");
    let cases = [
        (&broken, "c", "broken.xml"),
        (&missing, "c", "missing.xml"),
        (&good, "nope", "no camera named 'nope'"),
    ];
    for (mjcf, camera, needle) in cases {
        let (code, stderr) = render(mjcf, camera, &out);
        assert_eq!(code, 2, "{}: {stderr}", mjcf.display());
        assert_eq!(
            stderr.trim_end().lines().count(),
            1,
            "not one line: {stderr}"
        );
        assert!(
            stderr.starts_with("edgegrasp: ") && stderr.contains(needle),
            "{stderr}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    assert!(
        !out.exists(),
        "a failed render must leave no output folder behind"
    );
}
