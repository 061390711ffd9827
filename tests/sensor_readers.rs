//! Every frame reader turns bad input into an error naming the file, never a
//! panic: truncated, random-byte and mismatched files, wrong types and
//! shapes, impossible intrinsics, all-invalid depth. Good files read back
//! the values written.

mod common;

use common::npy;
use edgegrasp::Error;
use edgegrasp::sensor::read;
use std::path::{Path, PathBuf};

fn real(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/real")
        .join(rel)
}

/// Random bytes from a seeded SplitMix64.
fn noise(len: usize, seed: u64) -> Vec<u8> {
    let mut s = seed;
    (0..len)
        .map(|_| {
            s = s.wrapping_add(0x9E3779B97F4A7C15);
            let z = (s ^ (s >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
            (z ^ (z >> 27)) as u8
        })
        .collect()
}

fn expect_input_error<T>(what: &str, path: &Path, result: edgegrasp::Result<T>) {
    match result {
        Err(e @ Error::Input { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.contains(&path.display().to_string()),
                "{what}: message does not name the file: {msg}"
            );
            assert!(!msg.contains('\n'), "{what}: not one line: {msg}");
        }
        Err(other) => panic!("{what}: expected an input error, got {other:?}"),
        Ok(_) => panic!("{what}: expected an input error, got a result"),
    }
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn png_readers_reject_bad_files() {
    let dir = tempfile::tempdir().unwrap();
    let color = std::fs::read(real("ucn/000000-color.png")).unwrap();
    let depth = std::fs::read(real("ucn/000000-depth.png")).unwrap();
    let truncated = write(dir.path(), "truncated.png", &color[..color.len() / 2]);
    expect_input_error("truncated colour", &truncated, read::read_color(&truncated));
    let random = write(dir.path(), "random.png", &noise(5000, 1));
    expect_input_error("random colour", &random, read::read_color(&random));
    let empty = write(dir.path(), "empty.png", b"");
    expect_input_error("empty colour", &empty, read::read_color(&empty));
    let missing = dir.path().join("missing.png");
    expect_input_error("missing colour", &missing, read::read_color(&missing));
    let half_depth = write(dir.path(), "half-depth.png", &depth[..depth.len() / 3]);
    expect_input_error(
        "truncated depth",
        &half_depth,
        read::read_depth_png(&half_depth, 0.001),
    );
    // An 8-bit colour image is no depth image.
    let rgb_as_depth = real("ucn/000000-color.png");
    expect_input_error(
        "RGB as depth",
        &rgb_as_depth,
        read::read_depth_png(&rgb_as_depth, 0.001),
    );
}

#[test]
fn depth_png_reads_millimetres_and_marks_holes() {
    let d = read::read_depth_png(&real("ucn/000000-depth.png"), 0.001).unwrap();
    let raw = image::open(real("ucn/000000-depth.png"))
        .unwrap()
        .into_luma16();
    let (u, v) = (320, 240);
    let mm = raw.get_pixel(u, v).0[0];
    assert_eq!(d.pixels[(v * 640 + u) as usize], (mm as f64 * 0.001) as f32);
    let holes = raw.pixels().filter(|p| p.0[0] == 0).count();
    assert_eq!(d.pixels.iter().filter(|z| z.is_nan()).count(), holes);
    assert!(holes > 0, "the UCN frames have holes");
}

#[test]
fn npy_reader_checks_dtype_shape_and_length() {
    let dir = tempfile::tempdir().unwrap();
    let metres: Vec<u8> = [0.5f32, 1.0, f32::NAN, 0.0, 2.0, 3.0]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let good = write(dir.path(), "good.npy", &npy("<f4", "(2, 3)", &metres));
    let r = read::read_depth_npy(&good).unwrap();
    assert_eq!((r.width, r.height), (3, 2));
    assert_eq!(r.pixels[0], 0.5);
    assert!(
        r.pixels[2].is_nan() && r.pixels[3].is_nan(),
        "NaN and 0 mean no reading"
    );
    let mm: Vec<u8> = [500u16, 0, 1500, 2000]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let good_mm = write(dir.path(), "mm.npy", &npy("<u2", "(2, 2, 1)", &mm));
    let r = read::read_depth_npy(&good_mm).unwrap();
    assert_eq!(r.pixels[0], 0.5);
    assert!(r.pixels[1].is_nan());

    let cases = [
        ("f8.npy", npy("<f8", "(2, 3)", &[0u8; 48])),
        ("shape.npy", npy("<f4", "(2, 3, 2)", &[0u8; 48])),
        ("short.npy", npy("<f4", "(2, 3)", &metres[..10])),
        ("random.npy", noise(300, 2)),
        ("header.npy", b"\x93NUMPY\x01\x00\xff\x00{'descr'".to_vec()),
    ];
    for (name, bytes) in cases {
        let p = write(dir.path(), name, &bytes);
        expect_input_error(name, &p, read::read_depth_npy(&p));
    }
}

#[test]
fn pcd_reader_rejects_truncated_random_and_unorganized_clouds() {
    let dir = tempfile::tempdir().unwrap();
    let pcd = std::fs::read(real("pcl/milk_cartoon_all_small_clorox.pcd")).unwrap();
    for (k, cut) in [pcd.len() / 2, pcd.len() - 5000, 300, 20]
        .into_iter()
        .enumerate()
    {
        let p = write(dir.path(), &format!("cut{k}.pcd"), &pcd[..cut]);
        expect_input_error("truncated PCD", &p, read::read_pcd(&p, None));
    }
    // Corrupt the compressed payload past the header.
    let header_end = pcd.windows(5).position(|w| w == b"DATA ").unwrap() + 30;
    let mut corrupt = pcd.clone();
    for (i, b) in noise(20000, 3).into_iter().enumerate() {
        corrupt[header_end + 8 + i] = b;
    }
    let p = write(dir.path(), "corrupt.pcd", &corrupt);
    let _ = read::read_pcd(&p, None).map(|f| assert_eq!(f.width(), 640)); // an error, or a frame; never a panic
    let random = write(dir.path(), "random.pcd", &noise(4000, 4));
    expect_input_error("random PCD", &random, read::read_pcd(&random, None));
    let ascii = "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n0 0 1\n0 1 1\n1 0 1\n";
    let unorganized = write(dir.path(), "unorganized.pcd", ascii.as_bytes());
    expect_input_error(
        "unorganized PCD",
        &unorganized,
        read::read_pcd(&unorganized, None),
    );
    // 2x2 points of a pinhole with f = 100 px and centre (0.5, 0.5), one missing.
    let header = ascii.split("DATA ascii\n").next().unwrap().to_string() + "DATA ascii\n";
    let organized = header
        .replace("WIDTH 3\nHEIGHT 1", "WIDTH 2\nHEIGHT 2")
        .replace("POINTS 3", "POINTS 4")
        + "-0.005 -0.005 1\n0.005 -0.005 1\n-0.005 0.005 1\nnan nan nan\n";
    let small = write(dir.path(), "small.pcd", organized.as_bytes());
    let f = read::read_pcd(&small, None).unwrap();
    assert_eq!((f.width(), f.height()), (2, 2));
    assert!(f.depth[3].is_nan() && f.depth[0] == 1.0);
    let k = f.intrinsics;
    assert!(
        (k.fx - 100.0).abs() < 1e-3 && (k.fy - 100.0).abs() < 1e-3 && (k.cx - 0.5).abs() < 1e-6,
        "{k:?}"
    );
}

#[test]
fn camera_and_frame_assembly_reject_impossible_values() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "zero_fx.json",
            r#"{"fx": 0, "fy": 500, "cx": 320, "cy": 240, "width": 640, "height": 480}"#,
        ),
        (
            "negative_fy.json",
            r#"{"fx": 500, "fy": -1, "cx": 320, "cy": 240, "width": 640, "height": 480}"#,
        ),
        (
            "missing.json",
            r#"{"fx": 500, "fy": 500, "cx": 320, "width": 640, "height": 480}"#,
        ),
        (
            "huge.json",
            r#"{"fx": 1e400, "fy": 500, "cx": 320, "cy": 240, "width": 640, "height": 480}"#,
        ),
        ("not_json.json", "fx = 500"),
        (
            "pose.json",
            r#"{"fx": 500, "fy": 500, "cx": 320, "cy": 240, "width": 640, "height": 480, "world_from_camera": [1, 2]}"#,
        ),
    ];
    for (name, text) in cases {
        let p = write(dir.path(), name, text.as_bytes());
        expect_input_error(name, &p, read::read_camera(&p));
    }
    // UCN's own keys are understood.
    let ucn = read::read_camera(&real("ucn/camera_params.json")).unwrap();
    assert_eq!((ucn.cx, ucn.width), (322.549, 640));

    // Colour and depth of different sizes; an all-invalid depth.
    let small =
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(4, 3, vec![700; 12]).unwrap();
    let small_path = dir.path().join("small-depth.png");
    small.save(&small_path).unwrap();
    let color = real("ucn/000000-color.png");
    let camera = real("ucn/camera_params.json");
    expect_input_error(
        "mismatched sizes",
        &small_path,
        read::read_frame(&color, &small_path, &camera, None),
    );
    let zeros =
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(640, 480, vec![0; 640 * 480])
            .unwrap();
    let zero_path = dir.path().join("zero-depth.png");
    zeros.save(&zero_path).unwrap();
    expect_input_error(
        "all-invalid depth",
        &zero_path,
        read::read_frame(&color, &zero_path, &camera, None),
    );
}
