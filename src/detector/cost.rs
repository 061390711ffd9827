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
    f_c(
        [config.w1, config.w2, config.w3],
        f.a_b,
        f.a_axis,
        f.c_z_norm,
    )
}

/// f_c = w1 a_b + w2 a_axis + w3 c_z (c_z normalised).
fn f_c(w: [f64; 3], a_b: f64, a_axis: f64, c_z_norm: f64) -> f64 {
    w[0] * a_b + w[1] * a_axis + w[2] * c_z_norm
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

/// What the ranking needs of one handle: what the detector computes, and
/// what `candidates.csv` keeps, so `ablate` and `sweep` rank exactly as the
/// detector does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RankInput {
    pub id: usize,
    pub segment: u32,
    /// a_b and a_axis; None when a side has no boundary line (it ranks last).
    pub lines: Option<(f64, f64)>,
    /// c_z (m).
    pub c_z: f64,
    /// Distance of c from its segment's centroid in the surface (m).
    pub centre_offset: f64,
    /// c and the closing axis a, camera frame.
    pub center: [f64; 3],
    pub closing: [f64; 3],
}

/// The ranking's weights and tolerances (from [`DetectorConfig`], weights overridable for a sweep).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RankParams {
    pub w: [f64; 3],
    pub c_z_min_range: f64,
    pub cost_resolution: f64,
    pub duplicate_distance: f64,
    pub duplicate_angle_deg: f64,
}

impl RankParams {
    pub fn from_config(c: &DetectorConfig) -> RankParams {
        RankParams {
            w: [c.w1, c.w2, c.w3],
            c_z_min_range: c.c_z_min_range,
            cost_resolution: c.cost_resolution,
            duplicate_distance: c.duplicate_distance,
            duplicate_angle_deg: c.duplicate_angle_deg,
        }
    }
}

/// The ranking of a frame's valid handles, the one used by the detector,
/// `ablate` and `sweep`.
#[derive(Clone, Debug, PartialEq)]
pub struct Ranking {
    /// f_c per input (None without lines); c_z normalised over the inputs with lines.
    pub costs: Vec<Option<f64>>,
    /// Indices into the inputs, best first: ascending f_c at `cost_resolution`
    /// (undefined last), then nearer the segment's middle, then by id.
    pub order: Vec<usize>,
    /// Per input: the better-ranked handle (its id) it nearly duplicates (same
    /// segment, centres within `duplicate_distance`, axes within
    /// `duplicate_angle_deg`); such a handle gets no rank.
    pub duplicate_of: Vec<Option<usize>>,
}

/// f_c of each input (None without lines), c_z normalised over `depth_range`.
pub fn costs(items: &[RankInput], depth_range: (f64, f64), p: &RankParams) -> Vec<Option<f64>> {
    items
        .iter()
        .map(|it| {
            it.lines.map(|(a_b, a_axis)| {
                f_c(
                    p.w,
                    a_b,
                    a_axis,
                    normalise_depth(it.c_z, depth_range, p.c_z_min_range),
                )
            })
        })
        .collect()
}

/// Ranks `items`; c_z is normalised over `depth_range` (the detector uses
/// the range of the frame's valid handles).
pub fn rank(items: &[RankInput], depth_range: (f64, f64), p: &RankParams) -> Ranking {
    let costs = costs(items, depth_range, p);
    let bucket = |i: usize| costs[i].map_or(i64::MAX, |c| (c / p.cost_resolution).floor() as i64);
    let mut sorted: Vec<usize> = (0..items.len()).collect();
    sorted.sort_by(|&a, &b| {
        bucket(a)
            .cmp(&bucket(b))
            .then(items[a].centre_offset.total_cmp(&items[b].centre_offset))
            .then(items[a].id.cmp(&items[b].id))
    });
    let cos_max = p.duplicate_angle_deg.to_radians().cos();
    let mut duplicate_of = vec![None; items.len()];
    let mut order: Vec<usize> = Vec::new();
    for i in sorted {
        let (a, c) = (&items[i], nalgebra::Vector3::from(items[i].center));
        let twin = order.iter().find(|&&j| {
            let b = &items[j];
            b.segment == a.segment
                && (nalgebra::Vector3::from(b.center) - c).norm() <= p.duplicate_distance
                && nalgebra::Vector3::from(b.closing)
                    .dot(&nalgebra::Vector3::from(a.closing))
                    .abs()
                    >= cos_max
        });
        match twin {
            Some(&j) => duplicate_of[i] = Some(items[j].id),
            None => order.push(i),
        }
    }
    Ranking {
        costs,
        order,
        duplicate_of,
    }
}

/// The depth range of the inputs that have lines ((MAX, MIN) when none has).
pub fn depth_range(items: &[RankInput]) -> (f64, f64) {
    items
        .iter()
        .filter(|it| it.lines.is_some())
        .fold((f64::MAX, f64::MIN), |(lo, hi), it| {
            (lo.min(it.c_z), hi.max(it.c_z))
        })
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

    #[test]
    fn ranking_orders_by_cost_and_suppresses_near_duplicates() {
        let item = |id: usize, a_axis: f64, x: f64, angle_deg: f64| RankInput {
            id,
            segment: 0,
            lines: Some((0.0, a_axis)),
            c_z: 0.6,
            centre_offset: 0.0,
            center: [x, 0.0, 0.6],
            closing: [
                angle_deg.to_radians().cos(),
                angle_deg.to_radians().sin(),
                0.0,
            ],
        };
        let items = [
            item(0, 0.30, 0.00, 0.0),
            item(1, 0.10, 0.00, 2.0),   // best; 0 duplicates it
            item(2, 0.20, 0.05, 0.0),   // 5 cm away: its own handle
            item(3, 0.25, 0.001, 45.0), // same place, other axis: its own handle
        ];
        let p = RankParams {
            w: [0.0, 1.0, 0.0],
            c_z_min_range: 0.05,
            cost_resolution: 0.005,
            duplicate_distance: 0.02,
            duplicate_angle_deg: 10.0,
        };
        let r = rank(&items, depth_range(&items), &p);
        assert_eq!(r.order, vec![1, 2, 3]);
        assert_eq!(r.duplicate_of, vec![Some(1), None, None, None]);
        assert!((r.costs[0].unwrap() - 0.30).abs() < 1e-12);
    }
}
