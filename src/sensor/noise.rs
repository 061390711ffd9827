//! Sensor noise: what a real depth camera does to a perfect render. Models
//! `none`, `gaussian`, `kinect_v1` (Nguyen et al. 2012: axial and lateral
//! noise, disparity quantised to 1/8 px with a 7.5 cm baseline, dropout at
//! depth discontinuities and grazing angles) and `realsense` (axial noise
//! growing with z^2). Every draw comes from one seeded ChaCha stream, pixel
//! by pixel in raster order: the same seed gives the same frame, bit for bit.

use super::Frame;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use serde::{Deserialize, Serialize};

/// A depth noise model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum DepthNoise {
    /// The render as it is.
    None,
    /// Independent Gaussian noise of fixed standard deviation (m).
    Gaussian { sigma: f64 },
    /// Microsoft Kinect v1 (structured light).
    KinectV1,
    /// Intel RealSense D4xx (active stereo): sigma_z = sigma_at_1m z^2.
    Realsense {
        #[serde(default = "default_realsense_sigma")]
        sigma_at_1m: f64,
    },
}

fn default_realsense_sigma() -> f64 {
    0.0025
}

/// Depth and colour noise applied to a rendered frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseModel {
    pub depth: DepthNoise,
    /// Standard deviation of per-channel colour noise (0-255 units). (default: 0)
    #[serde(default)]
    pub color_sigma: f64,
}

/// The largest depth noise accepted (m): far beyond any real sensor.
pub const MAX_DEPTH_SIGMA: f64 = 0.1;

impl NoiseModel {
    /// Checks every parameter is finite and in range; the error names the key.
    pub fn validate(&self, at: &str) -> Result<(), String> {
        let check = |key: &str, v: f64, max: f64| {
            if v.is_finite() && (0.0..=max).contains(&v) {
                Ok(())
            } else {
                Err(format!("{at}.{key}: must be within [0, {max}], got {v}"))
            }
        };
        match self.depth {
            DepthNoise::Gaussian { sigma } => check("depth.sigma", sigma, MAX_DEPTH_SIGMA)?,
            DepthNoise::Realsense { sigma_at_1m } => {
                check("depth.sigma_at_1m", sigma_at_1m, MAX_DEPTH_SIGMA)?
            }
            DepthNoise::None | DepthNoise::KinectV1 => {}
        }
        check("color_sigma", self.color_sigma, 255.0)
    }
}

impl Default for NoiseModel {
    fn default() -> Self {
        NoiseModel {
            depth: DepthNoise::None,
            color_sigma: 0.0,
        }
    }
}

/// Kinect v1 constants (Nguyen, Izadi, Lovell 2012; Khoshelham and Elberink 2012).
pub mod kinect {
    /// Projector-camera baseline (m).
    pub const BASELINE: f64 = 0.075;
    /// Disparity resolution (px).
    pub const DISPARITY_STEP: f64 = 1.0 / 8.0;
    /// Axial standard deviation at depth z (m), as measured (quantisation included).
    pub fn axial_sigma(z: f64) -> f64 {
        0.0012 + 0.0019 * (z - 0.4).powi(2)
    }
    /// Lateral standard deviation (px) for a surface seen at angle theta (rad) from its normal.
    pub fn lateral_sigma_px(theta: f64) -> f64 {
        let theta = theta.min(std::f64::consts::FRAC_PI_2 - 1e-3);
        0.8 + 0.035 * theta / (std::f64::consts::FRAC_PI_2 - theta)
    }
    /// Depth step between neighbouring disparity levels at depth z (m), for focal length f (px).
    pub fn quantisation_step(z: f64, f: f64) -> f64 {
        z * z * DISPARITY_STEP / (BASELINE * f)
    }
    /// Depth jumps larger than this fraction of z shadow their far side.
    pub const EDGE_RATIO: f64 = 0.02;
    /// Probability that a pixel next to a depth discontinuity reads nothing.
    pub const EDGE_DROPOUT: f64 = 0.7;
    /// Incidence angles beyond which readings start to fail, and always fail (rad).
    pub const GRAZING_START: f64 = 75.0 * std::f64::consts::PI / 180.0;
    pub const GRAZING_END: f64 = 85.0 * std::f64::consts::PI / 180.0;
}

/// Standard normal draws by Box-Muller from the ChaCha stream.
struct Normal {
    rng: ChaCha8Rng,
    spare: Option<f64>,
}

impl Normal {
    fn new(seed: u64) -> Normal {
        Normal {
            rng: ChaCha8Rng::seed_from_u64(seed),
            spare: None,
        }
    }
    fn uniform(&mut self) -> f64 {
        crate::geometry::uniform(&mut self.rng)
    }
    fn sample(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let (u1, u2) = (self.uniform().max(f64::MIN_POSITIVE), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// Incidence angle (rad) between the viewing ray and the surface at each
/// pixel, from central differences of the back-projected points; NaN where unknown.
fn incidence_angles(frame: &Frame) -> Vec<f64> {
    let (w, h) = (frame.width() as usize, frame.height() as usize);
    let k = &frame.intrinsics;
    let point = |u: usize, v: usize| {
        let z = frame.depth[v * w + u] as f64;
        z.is_finite()
            .then(|| k.back_project(u as f64, v as f64, z).coords)
    };
    let mut out = vec![f64::NAN; w * h];
    for v in 1..h.saturating_sub(1) {
        for u in 1..w.saturating_sub(1) {
            let (Some(c), Some(l), Some(r), Some(t), Some(b)) = (
                point(u, v),
                point(u - 1, v),
                point(u + 1, v),
                point(u, v - 1),
                point(u, v + 1),
            ) else {
                continue;
            };
            let Some(n) = (r - l).cross(&(b - t)).try_normalize(1e-12) else {
                continue;
            };
            out[v * w + u] = n.dot(&c.normalize()).abs().min(1.0).acos();
        }
    }
    out
}

/// Whether a pixel has a 4-neighbour more than `ratio` z away in depth, or none.
fn near_discontinuity(frame: &Frame, ratio: f64) -> Vec<bool> {
    let (w, h) = (frame.width() as usize, frame.height() as usize);
    let mut out = vec![false; w * h];
    for v in 0..h {
        for u in 0..w {
            let z = frame.depth[v * w + u] as f64;
            if !z.is_finite() {
                continue;
            }
            let jump = |j: usize| {
                let zj = frame.depth[j] as f64;
                !zj.is_finite() || (z - zj).abs() > ratio * z.min(zj)
            };
            out[v * w + u] = crate::geometry::neighbours4(v * w + u, w, h).any(jump);
        }
    }
    out
}

/// The frame a sensor with this noise would have returned. `seed` fixes every draw.
pub fn apply(frame: &Frame, model: &NoiseModel, seed: u64) -> Frame {
    let mut normal = Normal::new(seed);
    let mut out = frame.clone();
    let (w, h) = (frame.width() as usize, frame.height() as usize);
    match &model.depth {
        DepthNoise::None => {}
        DepthNoise::Gaussian { sigma } => {
            for d in out.depth.iter_mut().filter(|d| d.is_finite()) {
                *d = (*d as f64 + sigma * normal.sample()) as f32;
            }
        }
        DepthNoise::Realsense { sigma_at_1m } => {
            let edges = near_discontinuity(frame, kinect::EDGE_RATIO);
            for (i, d) in out.depth.iter_mut().enumerate() {
                let z = *d as f64;
                if !z.is_finite() {
                    continue;
                }
                let (n, drop) = (normal.sample(), normal.uniform());
                *d = if edges[i] && drop < kinect::EDGE_DROPOUT / 2.0 {
                    f32::NAN
                } else {
                    (z + sigma_at_1m * z * z * n) as f32
                };
            }
        }
        DepthNoise::KinectV1 => {
            let f = frame.intrinsics.fx;
            let angles = incidence_angles(frame);
            let edges = near_discontinuity(frame, kinect::EDGE_RATIO);
            for v in 0..h {
                for u in 0..w {
                    let i = v * w + u;
                    if !frame.depth[i].is_finite() {
                        continue;
                    }
                    let theta = if angles[i].is_finite() {
                        angles[i]
                    } else {
                        0.0
                    };
                    // Lateral noise: the reading comes from a displaced pixel.
                    let lateral = kinect::lateral_sigma_px(theta);
                    let (du, dv) = (normal.sample() * lateral, normal.sample() * lateral);
                    let (su, sv) = ((u as f64 + du).round(), (v as f64 + dv).round());
                    let (axial, drop) = (normal.sample(), normal.uniform());
                    let inside = su >= 0.0 && sv >= 0.0 && (su as usize) < w && (sv as usize) < h;
                    let z = if inside {
                        frame.depth[sv as usize * w + su as usize] as f64
                    } else {
                        f64::NAN
                    };
                    let grazing = ((theta - kinect::GRAZING_START)
                        / (kinect::GRAZING_END - kinect::GRAZING_START))
                        .clamp(0.0, 1.0);
                    let dropped = (edges[i] && drop < kinect::EDGE_DROPOUT) || drop < grazing;
                    out.depth[i] = if !z.is_finite() || dropped {
                        f32::NAN
                    } else {
                        // Nguyen's sigma is measured with quantisation in it: add
                        // only what quantisation does not already contribute.
                        let step = kinect::quantisation_step(z, f);
                        let sigma = (kinect::axial_sigma(z).powi(2) - step * step / 12.0)
                            .max(0.0)
                            .sqrt();
                        let noisy = z + sigma * axial;
                        let disparity = kinect::BASELINE * f / noisy;
                        let quantised =
                            (disparity / kinect::DISPARITY_STEP).round() * kinect::DISPARITY_STEP;
                        (kinect::BASELINE * f / quantised) as f32
                    };
                }
            }
        }
    }
    if model.color_sigma > 0.0 {
        for c in out.color.iter_mut() {
            *c = (*c as f64 + model.color_sigma * normal.sample())
                .round()
                .clamp(0.0, 255.0) as u8;
        }
    }
    out
}
