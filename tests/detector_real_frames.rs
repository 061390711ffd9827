//! On real sensor frames from other groups (RealSense and Kinect v1, in
//! tests/data/real), the detector runs and proposes handles on objects,
//! never within 1 cm of the table: each is checked against the frame's
//! dominant plane, found here by RANSAC independently of the detector.

use edgegrasp::detector::{Detector, DetectorConfig};
use edgegrasp::gripper::GripperModel;
use edgegrasp::sensor::{Frame, read};
use nalgebra::Vector3;
use std::path::PathBuf;

fn data(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/real")
        .join(rel)
}

/// SplitMix64: a tiny, portable, seeded generator for the RANSAC draws.
struct SplitMix(u64);
impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
}

/// The plane (unit normal towards the camera, offset) with the most points within 1 cm.
fn dominant_plane(frame: &Frame) -> (Vector3<f64>, f64) {
    let k = &frame.intrinsics;
    let w = frame.width() as usize;
    let pts: Vec<Vector3<f64>> = (0..frame.depth.len())
        .step_by(7)
        .filter(|&i| frame.depth[i].is_finite())
        .map(|i| {
            k.back_project((i % w) as f64, (i / w) as f64, frame.depth[i] as f64)
                .coords
        })
        .collect();
    let mut rng = SplitMix(7);
    let mut best = (0usize, Vector3::z(), 0.0);
    for _ in 0..400 {
        let pick = |r: &mut SplitMix| pts[(r.next() % pts.len() as u64) as usize];
        let (a, b, c) = (pick(&mut rng), pick(&mut rng), pick(&mut rng));
        let Some(mut n) = (b - a).cross(&(c - a)).try_normalize(1e-9) else {
            continue;
        };
        if n.dot(&a) > 0.0 {
            n = -n; // face the camera
        }
        let d = -n.dot(&a);
        let inliers = pts.iter().filter(|p| (n.dot(p) + d).abs() < 0.01).count();
        if inliers > best.0 {
            best = (inliers, n, d);
        }
    }
    (best.1, best.2)
}

/// Runs the detector on a frame and checks its handles; returns how many
/// lie on objects (more than 1.5 cm above the dominant plane).
fn check(name: &str, frame: Frame) -> usize {
    let detector = Detector::new(DetectorConfig::default(), GripperModel::franka_hand());
    let detection = detector.detect(&frame);
    let (n, d) = dominant_plane(&frame);
    let heights: Vec<f64> = detection
        .handles()
        .map(|h| n.dot(&Vector3::from(h.center)) + d)
        .collect();
    let on_objects = heights.iter().filter(|&&h| h > 0.015).count();
    eprintln!(
        "{name}: {} valid points, {} hypotheses, {} handles, {on_objects} above the dominant plane, {:.0} ms",
        detection.valid_points,
        detection.candidates.len(),
        heights.len(),
        detection.timings.total_ms
    );
    // No valid handle on the table: every centre at least 1 cm above it.
    assert!(
        heights.iter().all(|&h| h > 0.01),
        "{name}: a handle within 1 cm of the dominant plane (heights {heights:?})"
    );
    for c in detection.handles() {
        let v = Vector3::from(c.closing);
        assert!((v.norm() - 1.0).abs() < 1e-9 && v.dot(&Vector3::from(c.approach)).abs() < 1e-6);
        assert!(
            c.width > 0.0 && c.width <= detector.hand.max_opening,
            "{name}: width {}",
            c.width
        );
    }
    on_objects
}

#[test]
fn realsense_tabletop_frames_get_handles_on_objects() {
    // Five cluttered tabletops with graspable mugs, cans and boxes: handles
    // on objects in at least four of them (000002's only handle sits low,
    // 1.3 cm up, between the mustard bottle and the cracker box).
    let mut with_handles = Vec::new();
    for i in 0..5 {
        let color = data(&format!("ucn/{i:06}-color.png"));
        let depth = data(&format!("ucn/{i:06}-depth.png"));
        let frame =
            read::read_frame(&color, &depth, &data("ucn/camera_params.json"), None).unwrap();
        if check(&format!("ucn/{i:06}"), frame) > 0 {
            with_handles.push(i);
        }
    }
    assert!(
        with_handles.len() >= 4,
        "handles on objects only in frames {with_handles:?}"
    );
}

#[test]
fn kinect_pcd_frames_run() {
    // The Kinect v1 floor scene: the bottles' boundary lines come out 13 deg
    // apart at this noise, beyond theta_r = 10 deg, so no handle is required
    // here; none may lie on the floor.
    let milk = read::read_pcd(&data("pcl/milk_cartoon_all_small_clorox.pcd"), None).unwrap();
    check("milk_cartoon_all_small_clorox", milk);
    // A laptop and a box, both far wider than the hand's 8 cm opening: the
    // detector must run, but no object there fits the gripper from this view.
    let laptop = read::read_pcd(&data("pcl/frame_20121214T142255.814212.pcd"), None).unwrap();
    check("frame_20121214T142255.814212", laptop);
}
