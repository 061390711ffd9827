//! Ranking (paper, "Rank the handles"): the cost
//! f_c = w1 a_b + w2 a_axis + w3 c_z, with a_b = 1 - |u+ . u-|,
//! a_axis = |a . u_mean| (both in the image, where the lines are fitted) and
//! c_z the handle's depth normalised to [0, 1] over the frame's valid handles
//! (0 = nearest the camera). Handles are ranked by ascending cost.

use super::config::DetectorConfig;
use crate::geometry::line::Line2;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// The paper's three ranking features of a handle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Features {
    /// a_b = 1 - |u+ . u-|: 0 when the boundary lines are parallel.
    pub a_b: f64,
    /// a_axis = |a . u_mean|: 0 when the closing axis is perpendicular to the lines.
    pub a_axis: f64,
    /// c_z: depth of the handle centre (m).
    pub c_z: f64,
    /// c_z normalised over the frame's valid handles (0 = nearest).
    pub c_z_norm: f64,
}

/// (a_b, a_axis) of two boundary lines and the closing axis's image direction.
pub fn line_features(plus: &Line2, minus: &Line2, closing_img: Vector2<f64>) -> (f64, f64) {
    let (up, mut um) = (plus.direction(), minus.direction());
    let dot = up.dot(&um);
    if dot < 0.0 {
        um = -um;
    }
    let a_b = 1.0 - dot.abs().min(1.0);
    let mean = (up + um).try_normalize(1e-12).unwrap_or(up);
    (a_b, closing_img.dot(&mean).abs().min(1.0))
}

/// f_c for features whose c_z is already normalised.
pub fn cost(f: &Features, config: &DetectorConfig) -> f64 {
    config.w1 * f.a_b + config.w2 * f.a_axis + config.w3 * f.c_z_norm
}

/// Min-max normalisation of c_z: (c_z - z_min) / max(z_max - z_min, min_range),
/// clamped to [0, 1]. The floor keeps millimetre differences between handles
/// at one depth from being stretched over the whole [0, 1].
pub fn normalise_depth(c_z: f64, range: (f64, f64), min_range: f64) -> f64 {
    let (lo, hi) = range;
    let span = (hi - lo).max(min_range);
    if span <= 1e-12 {
        0.0
    } else {
        ((c_z - lo) / span).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(dx: f64, dy: f64) -> Line2 {
        let n = dx.hypot(dy);
        Line2 {
            point: [0.0, 0.0],
            direction: [dx / n, dy / n],
            start: [0.0; 2],
            end: [0.0; 2],
            rms: 0.0,
            points: 10,
        }
    }

    #[test]
    fn features_and_cost_follow_the_formula() {
        // l+ along x, l- 30 degrees off (pointing backwards, which must not matter).
        let (plus, minus) = (
            line(1.0, 0.0),
            line(-(30f64.to_radians().cos()), -(30f64.to_radians().sin())),
        );
        let closing = Vector2::new(0.0, 1.0);
        let (a_b, a_axis) = line_features(&plus, &minus, closing);
        assert!((a_b - (1.0 - 30f64.to_radians().cos())).abs() < 1e-12);
        // u_mean bisects the lines at 15 degrees: |a . u_mean| = sin 15.
        assert!((a_axis - 15f64.to_radians().sin()).abs() < 1e-12);
        let config = DetectorConfig {
            w1: 0.5,
            w2: 0.3,
            w3: 0.2,
            ..Default::default()
        };
        let c_z_norm = normalise_depth(0.7, (0.6, 1.0), 0.0);
        assert!((c_z_norm - 0.25).abs() < 1e-12);
        assert!((normalise_depth(0.601, (0.6, 0.602), 0.05) - 0.02).abs() < 1e-12);
        let f = Features {
            a_b,
            a_axis,
            c_z: 0.7,
            c_z_norm,
        };
        assert!((cost(&f, &config) - (0.5 * a_b + 0.3 * a_axis + 0.2 * 0.25)).abs() < 1e-12);
        assert_eq!(normalise_depth(0.8, (0.8, 0.8), 0.0), 0.0);
    }
}
