//! The depth noise models against the statistics they are built from. On a
//! plane at 1.0 m the Kinect v1 model's spread matches Nguyen et al.'s
//! 0.0012 + 0.0019 (z - 0.4)^2 within 15 %, its readings sit on the
//! disparity quantisation levels, and it drops pixels along a depth
//! discontinuity but none in the middle of a plane. Same seed, same frame.

use edgegrasp::sensor::Frame;
use edgegrasp::sensor::camera::CameraPreset;
use edgegrasp::sensor::noise::{self, DepthNoise, NoiseModel, kinect};

fn flat(depth: impl Fn(u32, u32) -> f32) -> Frame {
    let k = CameraPreset::by_name("kinect_v1").unwrap().intrinsics();
    let depth = (0..k.width * k.height)
        .map(|i| depth(i % k.width, i / k.width))
        .collect();
    Frame {
        color: vec![128; (3 * k.width * k.height) as usize],
        depth,
        intrinsics: k,
        world_from_camera: None,
        support_plane: None,
    }
}

fn kinect_model() -> NoiseModel {
    NoiseModel {
        depth: DepthNoise::KinectV1,
        color_sigma: 0.0,
    }
}

#[test]
fn kinect_spread_on_a_plane_at_one_metre_matches_nguyen() {
    let noisy = noise::apply(&flat(|_, _| 1.0), &kinect_model(), 7);
    let valid: Vec<f64> = noisy
        .depth
        .iter()
        .filter(|d| d.is_finite())
        .map(|&d| d as f64)
        .collect();
    assert!(
        valid.len() > 300_000,
        "only {} readings on a frontal plane",
        valid.len()
    );
    let mean = valid.iter().sum::<f64>() / valid.len() as f64;
    let sd = (valid.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / valid.len() as f64).sqrt();
    let expected = 0.0012 + 0.0019 * 0.6f64.powi(2);
    eprintln!(
        "kinect_v1 on a plane at 1.0 m: sd {:.3} mm (Nguyen {:.3} mm)",
        sd * 1e3,
        expected * 1e3
    );
    assert!(
        (sd - expected).abs() < 0.15 * expected,
        "sd {:.3} mm, Nguyen {:.3} mm",
        sd * 1e3,
        expected * 1e3
    );
    assert!((mean - 1.0).abs() < 1e-3, "mean {mean}");

    // Quantisation: few distinct levels, one disparity step (1/8 px) apart.
    let mut levels: Vec<f64> = valid.clone();
    levels.sort_by(f64::total_cmp);
    levels.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    assert!(
        levels.len() < 30,
        "{} distinct depths: not quantised",
        levels.len()
    );
    let step = kinect::quantisation_step(1.0, 525.0);
    let middle: Vec<&[f64]> = levels
        .windows(2)
        .filter(|w| (w[0] - 1.0).abs() < 0.004)
        .collect();
    assert!(!middle.is_empty());
    for w in middle {
        assert!(
            ((w[1] - w[0]) - step).abs() < 0.05 * step,
            "levels {:?} are not {step} apart",
            w
        );
    }
}

#[test]
fn kinect_drops_readings_at_a_discontinuity_but_not_inside_a_plane() {
    // Left half at 1.0 m, right half at 0.8 m: a step along column 320.
    let noisy = noise::apply(
        &flat(|u, _| if u < 320 { 1.0 } else { 0.8 }),
        &kinect_model(),
        11,
    );
    let (w, h) = (640usize, 480usize);
    let dropped = |u: usize, v: usize| noisy.depth[v * w + u].is_nan();
    let border = (10..h - 10)
        .filter(|&v| dropped(319, v) || dropped(320, v))
        .count();
    assert!(
        border > (h - 20) / 2,
        "only {border} of {} rows lose a reading at the step",
        h - 20
    );
    let inside = (10..h - 10)
        .flat_map(|v| [(100, v), (200, v), (450, v), (550, v)])
        .filter(|&(u, v)| dropped(u, v))
        .count();
    assert_eq!(inside, 0, "readings dropped in the middle of a plane");
}

#[test]
fn same_seed_same_frame_and_other_models_behave() {
    let plane = flat(|_, _| 1.0);
    let a = noise::apply(&plane, &kinect_model(), 3);
    let b = noise::apply(&plane, &kinect_model(), 3);
    let c = noise::apply(&plane, &kinect_model(), 4);
    let bits = |f: &Frame| f.depth.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));
    assert_ne!(bits(&a), bits(&c));

    let g = noise::apply(
        &plane,
        &NoiseModel {
            depth: DepthNoise::Gaussian { sigma: 0.004 },
            color_sigma: 3.0,
        },
        5,
    );
    let n = g.depth.len() as f64;
    let sd = (g
        .depth
        .iter()
        .map(|&d| (d as f64 - 1.0).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    assert!((sd - 0.004).abs() < 0.0002, "gaussian sd {sd}");
    let csd = (g
        .color
        .iter()
        .map(|&c| (c as f64 - 128.0).powi(2))
        .sum::<f64>()
        / g.color.len() as f64)
        .sqrt();
    assert!((csd - 3.0).abs() < 0.15, "colour sd {csd}");

    let far = flat(|_, _| 2.0);
    let r = noise::apply(
        &far,
        &NoiseModel {
            depth: DepthNoise::Realsense {
                sigma_at_1m: 0.0025,
            },
            color_sigma: 0.0,
        },
        6,
    );
    let sd = (r
        .depth
        .iter()
        .filter(|d| d.is_finite())
        .map(|&d| (d as f64 - 2.0).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    assert!(
        (sd - 0.0025 * 4.0).abs() < 0.0005,
        "realsense sd at 2 m {sd}"
    );
    assert_eq!(noise::apply(&plane, &NoiseModel::default(), 1), plane);
}
