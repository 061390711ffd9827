//! Total-least-squares line fits in the image plane.

use nalgebra::Vector2;

/// A fitted 2-D line: a point on it, its unit direction, and the extent of
/// the fitted points along it (for drawing and length checks).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Line2 {
    /// (x_c, y_c): the centroid of the fitted points (px).
    pub point: [f64; 2],
    /// u = (u_x, u_y): unit direction.
    pub direction: [f64; 2],
    /// The fitted points' end positions along the line (px).
    pub start: [f64; 2],
    pub end: [f64; 2],
    /// RMS distance of the points from the line (px).
    pub rms: f64,
    pub points: usize,
}

impl Line2 {
    pub fn direction(&self) -> Vector2<f64> {
        Vector2::from(self.direction)
    }

    /// Distance of a pixel from the (infinite) line.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        let d = Vector2::new(p[0] - self.point[0], p[1] - self.point[1]);
        let u = self.direction();
        (d.x * u.y - d.y * u.x).abs()
    }
}

/// Fits a line through at least two distinct points (principal axis of their scatter).
pub fn fit_line(points: &[[f64; 2]]) -> Option<Line2> {
    let n = points.len();
    if n < 2 {
        return None;
    }
    let mean = points
        .iter()
        .fold(Vector2::zeros(), |acc, p| acc + Vector2::from(*p))
        / n as f64;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let d = Vector2::from(*p) - mean;
        sxx += d.x * d.x;
        sxy += d.x * d.y;
        syy += d.y * d.y;
    }
    if sxx + syy <= 1e-12 {
        return None;
    }
    let (u, _, minor) = super::eigen::symmetric2_major_axis(sxx, sxy, syy);
    let along = |p: &[f64; 2]| (Vector2::from(*p) - mean).dot(&u);
    let (lo, hi) = points
        .iter()
        .map(along)
        .fold((f64::MAX, f64::MIN), |(lo, hi), t| (lo.min(t), hi.max(t)));
    let at = |t: f64| [mean.x + t * u.x, mean.y + t * u.y];
    Some(Line2 {
        point: [mean.x, mean.y],
        direction: [u.x, u.y],
        start: at(lo),
        end: at(hi),
        rms: (minor.max(0.0) / n as f64).sqrt(),
        points: n,
    })
}

/// A line fitted robustly: a first fit, then the points farther than
/// `max(floor, 2.5 rms)` from it are dropped and the rest refitted, twice.
pub fn fit_line_robust(points: &[[f64; 2]], floor: f64) -> Option<Line2> {
    let mut line = fit_line(points)?;
    for _ in 0..2 {
        let cut = floor.max(2.5 * line.rms);
        let inliers: Vec<[f64; 2]> = points
            .iter()
            .copied()
            .filter(|&p| line.distance(p) <= cut)
            .collect();
        if inliers.len() == line.points {
            break;
        }
        line = fit_line(&inliers)?;
    }
    Some(line)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_a_noisy_diagonal() {
        let pts: Vec<[f64; 2]> = (0..20)
            .map(|i| {
                [
                    i as f64,
                    2.0 * i as f64 + if i % 2 == 0 { 0.1 } else { -0.1 },
                ]
            })
            .collect();
        let line = fit_line(&pts).unwrap();
        let u = line.direction();
        assert!((u.y / u.x - 2.0).abs() < 0.01);
        assert!(line.rms < 0.1);
        assert!(line.distance([5.0, 10.0]) < 0.1);
        assert!(fit_line(&[[1.0, 1.0], [1.0, 1.0]]).is_none());
    }

    #[test]
    fn robust_fit_drops_outliers() {
        let mut pts: Vec<[f64; 2]> = (0..20).map(|i| [i as f64, 0.5 * i as f64]).collect();
        pts.push([3.0, 15.0]);
        pts.push([15.0, -9.0]);
        assert!(fit_line(&pts).unwrap().rms > 1.0);
        let line = fit_line_robust(&pts, 1.0).unwrap();
        assert_eq!(line.points, 20);
        let u = line.direction();
        assert!((u.y / u.x - 0.5).abs() < 1e-9);
    }
}
