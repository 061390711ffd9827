//! Physical fact: a camera at a known pose over a plane sees, at pixel (u, v),
//! the depth where the pixel's ray meets the plane. Checked at every pixel to
//! 1 mm, seen straight down and obliquely, and with each GL backend present.

mod common;

use nalgebra::Vector3;
use std::process::Command;

const W: u32 = 160;
const H: u32 = 120;
const FOVY_DEG: f64 = 45.0;

/// Expected depth at each pixel over the plane z = 0: where the pixel's ray,
/// computed from the pinhole model alone, meets the plane.
fn expected_plane_depth(cam: &common::TestCamera) -> Vec<f64> {
    let mut out = Vec::new();
    for v in 0..H {
        for u in 0..W {
            // The ray has unit camera depth, so its parameter at the plane is the depth.
            out.push(-cam.pos.z / cam.ray(u as f64, v as f64).z);
        }
    }
    out
}

fn assert_depth_matches(measured: &[f32], expected: &[f64], tolerance: f64, what: &str) {
    assert_eq!(measured.len(), expected.len());
    let mut worst = (0.0f64, 0usize);
    for (i, (&m, &e)) in measured.iter().zip(expected).enumerate() {
        assert!(
            m.is_finite(),
            "{what}: no depth at pixel {i}, expected {e:.4} m"
        );
        let err = (m as f64 - e).abs();
        if err > worst.0 {
            worst = (err, i);
        }
    }
    let (err, i) = worst;
    assert!(
        err <= tolerance,
        "{what}: pixel ({}, {}) off by {:.2} mm",
        i as u32 % W,
        i as u32 / W,
        err * 1e3
    );
}

#[test]
fn straight_down_plane_is_one_metre_everywhere() {
    let xml = common::world(
        W,
        H,
        "",
        &format!(r#"<camera name="cam" pos="0 0 1" fovy="{FOVY_DEG}"/>"#),
    );
    let view = common::render_xml(&xml, "cam");
    let expected = vec![1.0; (W * H) as usize];
    assert_depth_matches(&view.frame.depth, &expected, 1e-3, "straight down");
    assert!(
        view.segmentation.iter().all(|&b| b == 0),
        "the plane belongs to the world body"
    );
}

#[test]
fn oblique_plane_matches_ray_intersection() {
    let cam = common::TestCamera::new(
        [0.1, -0.6, 0.8],
        [1.0, 0.0, 0.0],
        [0.0, 0.8, 0.6],
        FOVY_DEG,
        W,
        H,
    );
    let view = common::render_xml(&common::world(W, H, "", &cam.xml("cam")), "cam");
    let expected = expected_plane_depth(&cam);
    assert_depth_matches(&view.frame.depth, &expected, 1e-3, "oblique");
    // The pose written to camera.json is the one the depth was rendered from.
    let pose = view
        .frame
        .world_from_camera
        .expect("simulated frames know their pose");
    assert!((pose.translation.vector - cam.pos).norm() < 1e-9);
    let forward = pose.rotation * Vector3::z();
    assert!(
        (forward - Vector3::new(0.0, 0.6, -0.8)).norm() < 1e-9,
        "camera looks along {forward:?}"
    );
}

/// Each backend in a process of its own (MuJoCo binds GL once per process),
/// through the CLI, which writes uint16 millimetres: 1 mm covers the rounding.
#[test]
fn every_available_backend_renders_the_plane_depth() {
    let dir = tempfile::tempdir().unwrap();
    let mjcf = dir.path().join("plane.xml");
    let xml = common::world(
        W,
        H,
        "",
        &format!(r#"<camera name="cam" pos="0 0 1" fovy="{FOVY_DEG}"/>"#),
    );
    std::fs::write(&mjcf, xml).unwrap();
    let exe = env!("CARGO_BIN_EXE_edgegrasp");
    let mut rendered = Vec::new();
    for backend in ["egl", "osmesa"] {
        let info = Command::new(exe)
            .arg("info")
            .env("MUJOCO_GL", backend)
            .output()
            .unwrap();
        if !info.status.success() {
            eprintln!(
                "skipping {backend}: {}",
                String::from_utf8_lossy(&info.stderr).trim()
            );
            continue;
        }
        let out = dir.path().join(backend);
        let status = Command::new(exe)
            .args(["render", "--mjcf"])
            .arg(&mjcf)
            .args(["--camera", "cam", "--out"])
            .arg(&out)
            .env("MUJOCO_GL", backend)
            .output()
            .unwrap();
        assert!(
            status.status.success(),
            "{backend}: {}",
            String::from_utf8_lossy(&status.stderr)
        );
        let (w, h, mm) = common::read_u16_png(&out.join("depth.png"));
        assert_eq!((w, h), (W, H));
        let worst = mm.iter().map(|&d| (d as i32 - 1000).abs()).max().unwrap();
        assert!(worst <= 1, "{backend}: depth.png off by {worst} mm");
        rendered.push(backend);
    }
    assert!(
        !rendered.is_empty(),
        "no GL backend could render; run scripts/install-deps"
    );
    eprintln!("backends checked: {rendered:?}");
}
