//! Sensor noise: what a real depth camera does to a perfect render. Models
//! `none`, `gaussian`, `kinect_v1` (Nguyen et al. 2012: axial and lateral
//! noise, disparity quantised to 1/8 px with a 7.5 cm baseline, dropout at
//! depth discontinuities and grazing angles) and `realsense` (axial noise
//! growing with z^2). Every draw comes from one seeded ChaCha stream, pixel
//! by pixel in raster order: the same seed gives the same frame, bit for bit.

use super::Frame;
use nalgebra::Vector3;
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

/// Standard normal draws from the ChaCha stream, by the ziggurat method
/// (Marsaglia and Tsang 2000, 128 layers, with Doornik's 2005 use of one
/// uniform for the layer and the abscissa): exact in distribution, and a
/// transcendental function for about one draw in 80 instead of three per
/// pair (Box-Muller's logarithm, root and sine-cosine), which made the noise
/// three quarters of a frame's render.
struct Normal {
    rng: ChaCha8Rng,
}

/// The ziggurat's layers: the base layer (the tail beyond `ZIGGURAT_R` and
/// the rectangle below it) and 127 rectangles, each of area `ZIGGURAT_V`
/// under the unnormalised density exp(-x^2 / 2).
const ZIGGURAT_LAYERS: usize = 128;
const ZIGGURAT_R: f64 = 3.442_619_855_899;
const ZIGGURAT_V: f64 = 9.912_563_035_262_17e-3;

/// The layers' right edges x (x[0] the base layer's equivalent width,
/// x[1] = R, decreasing to x[128] = 0) and the density there.
struct Ziggurat {
    x: [f64; ZIGGURAT_LAYERS + 1],
    density: [f64; ZIGGURAT_LAYERS + 1],
}

fn density(x: f64) -> f64 {
    (-0.5 * x * x).exp()
}

fn ziggurat() -> &'static Ziggurat {
    static TABLES: std::sync::OnceLock<Ziggurat> = std::sync::OnceLock::new();
    TABLES.get_or_init(|| {
        let mut x = [0.0; ZIGGURAT_LAYERS + 1];
        x[0] = ZIGGURAT_V / density(ZIGGURAT_R);
        x[1] = ZIGGURAT_R;
        // Each layer's top edge from its area; the last meets the peak at 0.
        for i in 2..ZIGGURAT_LAYERS {
            x[i] = (-2.0 * (ZIGGURAT_V / x[i - 1] + density(x[i - 1])).ln()).sqrt();
        }
        Ziggurat {
            x,
            density: x.map(density),
        }
    })
}

impl Normal {
    fn new(seed: u64) -> Normal {
        Normal {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
    fn uniform(&mut self) -> f64 {
        crate::geometry::uniform(&mut self.rng)
    }
    // Inlined: as a call, its state went through the stack on every draw
    // (a fifth of the noise's time; half the draws are the colour's).
    #[inline(always)]
    fn sample(&mut self) -> f64 {
        use rand_chacha::rand_core::Rng;
        let z = ziggurat();
        loop {
            let bits = self.rng.next_u64();
            // The low 7 bits pick the layer, the top 53 the abscissa in (-1, 1).
            let layer = (bits as usize) & (ZIGGURAT_LAYERS - 1);
            let u = 2.0 * ((bits >> 11) as f64 / (1u64 << 53) as f64) - 1.0;
            let x = u * z.x[layer];
            if x.abs() < z.x[layer + 1] {
                return x;
            }
            if layer == 0 {
                return self.tail(u < 0.0);
            }
            // The wedge between the rectangle and the curve.
            let y = z.density[layer] + self.uniform() * (z.density[layer + 1] - z.density[layer]);
            if y < density(x) {
                return x;
            }
        }
    }
    /// A draw from the tail beyond `ZIGGURAT_R` (Marsaglia 1964).
    fn tail(&mut self, negative: bool) -> f64 {
        loop {
            let x = self.uniform().max(f64::MIN_POSITIVE).ln() / ZIGGURAT_R;
            let y = self.uniform().max(f64::MIN_POSITIVE).ln();
            if -2.0 * y >= x * x {
                let t = ZIGGURAT_R - x;
                return if negative { -t } else { t };
            }
        }
    }
}

/// Incidence angle (rad) between the viewing ray and the surface at each
/// pixel, from central differences of the back-projected points; NaN where unknown.
fn incidence_angles(frame: &Frame) -> Vec<f64> {
    let (w, h) = (frame.width() as usize, frame.height() as usize);
    let k = &frame.intrinsics;
    // Each pixel back-projected once (NaN where no reading), not once per neighbour.
    let points: Vec<Vector3<f64>> = (0..w * h)
        .map(|i| {
            let z = frame.depth[i] as f64;
            if z.is_finite() {
                k.back_project((i % w) as f64, (i / w) as f64, z).coords
            } else {
                Vector3::repeat(f64::NAN)
            }
        })
        .collect();
    let mut out = vec![f64::NAN; w * h];
    for v in 1..h.saturating_sub(1) {
        for u in 1..w.saturating_sub(1) {
            let i = v * w + u;
            let c = points[i];
            let n = (points[i + 1] - points[i - 1]).cross(&(points[i + w] - points[i - w]));
            // cos = |n . c| / (|n| |c|), NaN through any missing neighbour.
            let norms = (n.norm_squared() * c.norm_squared()).sqrt();
            if norms > 1e-24 {
                out[i] = (n.dot(&c).abs() / norms).min(1.0).acos();
            }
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

#[cfg(test)]
mod tests {
    use super::*;
    use statrs::distribution::{ContinuousCDF, Normal as Gauss};

    /// The ziggurat's draws are standard normal: a million of them match
    /// the normal CDF to within 0.002 everywhere from -4 to 4 (the
    /// Kolmogorov distance of a million true draws is under 0.0016 with
    /// probability 0.99), with the tail beyond the base layer drawn as often
    /// as it should be.
    #[test]
    fn ziggurat_draws_follow_the_standard_normal() {
        let mut normal = Normal::new(11);
        let n = 1_000_000;
        let mut draws: Vec<f64> = (0..n).map(|_| normal.sample()).collect();
        draws.sort_by(f64::total_cmp);
        let gauss = Gauss::standard();
        let worst = draws
            .iter()
            .enumerate()
            .filter(|(_, x)| x.abs() < 4.0)
            .map(|(k, &x)| (gauss.cdf(x) - (k as f64 + 0.5) / n as f64).abs())
            .fold(0.0, f64::max);
        assert!(worst < 0.002, "CDF off by {worst:.4}");
        let tail = draws.iter().filter(|x| x.abs() > ZIGGURAT_R).count() as f64 / n as f64;
        let expected = 2.0 * (1.0 - gauss.cdf(ZIGGURAT_R));
        assert!(
            (tail - expected).abs() < 0.25 * expected,
            "tail beyond R: {tail:.6}, expected {expected:.6}"
        );
        let mean = draws.iter().sum::<f64>() / n as f64;
        let var = draws.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.005 && (var - 1.0).abs() < 0.01,
            "mean {mean}, variance {var}"
        );
    }
}
