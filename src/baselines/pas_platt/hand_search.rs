//! Stage 1 and 2 of the baseline: sampling, the local frame, the hand search
//! (Pas & Platt ISRR 2015 Sec. IV-B; GPD's `FingerHand`) and the antipodal
//! test (Sec. V-A; GPD's `Antipodal`).

use super::PasPlattConfig;
use super::quadric::Quadric;
use crate::detector::cloud::Cloud;
use crate::detector::support::Support;
use crate::gripper::GripperModel;
use nalgebra::{Isometry3, Matrix3, Rotation3, Unit, Vector3};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

/// How the points between the fingers hold against the closing direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Antipodal {
    /// No extremal point's normal lies in either friction cone.
    No,
    /// Only one side has such points.
    Half,
    /// Both sides have `min_viable` of them, facing each other.
    Full,
}

/// A collision-free hand placement holding points between its fingers.
#[derive(Clone, Debug)]
pub struct Grasp {
    /// The sampled point it was found at ([`Sample::id`]).
    pub sample: usize,
    /// Camera-frame unit vectors: the approach, the closing direction and
    /// the hand's vertical axis (approach x closing).
    pub approach: Vector3<f64>,
    pub closing: Vector3<f64>,
    pub axis: Vector3<f64>,
    /// Between the fingers, where the approach first meets the points there (m, camera frame).
    pub centre: Vector3<f64>,
    /// How far the fingertips reach past `centre` along the approach (m).
    pub grasp_depth: f64,
    /// Extent of the points between the fingers along the closing direction (m).
    pub width: f64,
    pub antipodal: Antipodal,
}

/// One calibrated view the hand search reads: its organized cloud and where
/// its camera is relative to the first view's, the frame hands are given in.
/// Pas & Platt's ISRR 2015 experiments fused two such views.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    pub cloud: &'a Cloud,
    pub first_from_view: Isometry3<f64>,
}

impl View<'_> {
    /// Pixel `i`'s point and normal in the first view's frame.
    fn point(&self, i: usize) -> (Vector3<f64>, Vector3<f64>) {
        let q = self.cloud.point(i).cast::<f64>();
        let n = self.cloud.normals[i].cast::<f64>();
        (
            self.first_from_view.transform_point(&q.into()).coords,
            self.first_from_view.rotation * n,
        )
    }
}

/// A sampled point: the view it was seen in and its pixel there.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sample {
    pub view: usize,
    pub pixel: usize,
}

impl Sample {
    /// One number per sample over all views: the pixel, after every pixel
    /// of the views before (so in one view, the pixel).
    pub fn id(&self, views: &[View]) -> usize {
        views[..self.view]
            .iter()
            .map(|v| v.cloud.len())
            .sum::<usize>()
            + self.pixel
    }
}

/// Pixels sampled uniformly (seeded), without replacement, from the valid
/// points with a normal above the support, over all views together.
pub fn sample_points(
    views: &[View],
    support: Option<&Support>,
    config: &PasPlattConfig,
) -> Vec<Sample> {
    let mut pool: Vec<Sample> = views
        .iter()
        .enumerate()
        .flat_map(|(v, view)| {
            (0..view.cloud.len())
                .filter(|&i| view.cloud.has_normal(i))
                .filter(move |&i| {
                    support.is_none_or(|s| s.height(&view.point(i).0) >= config.support_distance)
                })
                .map(move |pixel| Sample { view: v, pixel })
        })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let n = config.num_samples.min(pool.len());
    // A partial Fisher-Yates shuffle: the first n are the sample.
    let len = pool.len();
    for k in 0..n {
        let j = k + (crate::geometry::uniform(&mut rng) * (len - k) as f64) as usize;
        pool.swap(k, j.min(len - 1));
    }
    pool.truncate(n);
    pool
}

/// Points with normals (first view's frame) within `radius` of `p`, from
/// every view: each view's grid is read round `p`'s pixel there, every
/// `voxel` metres on the surface (every pixel when None).
fn neighbours(
    views: &[View],
    p: Vector3<f64>,
    radius: f64,
    voxel: Option<f64>,
) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    let mut out = Vec::new();
    for view in views {
        let cloud = view.cloud;
        let q = view
            .first_from_view
            .inverse_transform_point(&p.into())
            .coords;
        if q.z <= 0.0 {
            continue;
        }
        let (w, h) = (cloud.width as i64, cloud.height as i64);
        let r = ((radius * cloud.intrinsics.fx / q.z).ceil() as i64).clamp(1, 400);
        let [u, v] = cloud.intrinsics.pixel(&q);
        let (u0, v0) = (u.round() as i64, v.round() as i64);
        let step = voxel.map_or(1, |s| {
            (s * cloud.intrinsics.fx / q.z).round().max(1.0) as usize
        });
        for v in ((v0 - r).max(0)..=(v0 + r).min(h - 1)).step_by(step) {
            for u in ((u0 - r).max(0)..=(u0 + r).min(w - 1)).step_by(step) {
                let j = (v * w + u) as usize;
                if !cloud.has_normal(j) {
                    continue;
                }
                let (point, normal) = view.point(j);
                if (point - p).norm() <= radius {
                    out.push((point, normal));
                }
            }
        }
    }
    out
}

/// The hand's geometry in GPD's terms.
struct HandGeometry {
    /// Finger thickness along the closing direction (GPD's finger_width).
    t: f64,
    /// d + 2t: across the outsides of both fingers.
    outer: f64,
    /// Finger length (GPD's hand depth).
    depth: f64,
    /// Finger width along the vertical axis (GPD's hand height).
    height: f64,
}

/// Every hand found at `sample`: one per orientation at most.
pub fn search_hands(
    views: &[View],
    sample: Sample,
    support: Option<&Support>,
    hand: &GripperModel,
    config: &PasPlattConfig,
) -> Vec<Grasp> {
    let p = views[sample.view].point(sample.pixel).0;
    let local: Vec<Vector3<f64>> = neighbours(views, p, config.nn_radius, None)
        .into_iter()
        .map(|(q, _)| q)
        .collect();
    let Some(frame) = Quadric::fit(&local, p).and_then(|q| q.frame_at(p, Vector3::zeros())) else {
        return Vec::new();
    };
    let geom = HandGeometry {
        t: hand.finger_thickness,
        outer: hand.max_opening + 2.0 * hand.finger_thickness,
        depth: hand.finger_length,
        height: hand.finger_width,
    };
    let reach = (geom.outer - geom.t).max(geom.depth).max(geom.height / 2.0);
    // Every point blocks the hand; only points off the support can be held.
    let around = neighbours(views, p, reach, Some(config.voxel_size));
    let off_support =
        |q: &Vector3<f64>| support.is_none_or(|s| s.height(q) >= config.support_distance);
    let axis = Unit::new_normalize(frame.curvature_axis);
    let n = config.num_orientations;
    (0..n)
        .filter_map(|k| {
            let theta = -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * k as f64 / n as f64;
            let turn = Rotation3::from_axis_angle(&axis, theta);
            let approach = turn * -frame.normal;
            let closing = turn * frame.binormal;
            let vertical = approach.cross(&closing);
            let to_hand = Matrix3::from_rows(&[
                approach.transpose(),
                closing.transpose(),
                vertical.transpose(),
            ]);
            let pts: Vec<(Vector3<f64>, Vector3<f64>)> = around
                .iter()
                .map(|(q, nq)| (to_hand * (q - p), to_hand * nq))
                .filter(|(q, _)| q.z.abs() < geom.height / 2.0)
                .collect();
            let to_camera = to_hand.transpose();
            // The fingertips at `bite` stay above the support (it is solid, seen or not).
            let above = |bite: f64, left: f64, right: f64| {
                support.is_none_or(|s| {
                    [left, right + geom.t].iter().all(|&y| {
                        [-1.0, 1.0].iter().all(|&side| {
                            s.height(
                                &(p + to_camera * Vector3::new(bite, y, side * geom.height / 2.0)),
                            ) >= 0.0
                        })
                    })
                })
            };
            let placed = place_hand(&pts, &geom, config, above)?;
            let between: Vec<&(Vector3<f64>, Vector3<f64>)> = pts
                .iter()
                .filter(|(q, _)| off_support(&(p + to_camera * q)))
                .filter(|(q, _)| {
                    q.x > placed.bite - geom.depth
                        && q.x < placed.bite
                        && q.y > placed.left + geom.t
                        && q.y < placed.right
                })
                .collect();
            if between.is_empty() {
                return None;
            }
            let surface = between
                .iter()
                .map(|(q, _)| q.x)
                .fold(f64::INFINITY, f64::min);
            let (lo, hi) = extent(between.iter().map(|(q, _)| q.y));
            let middle = (placed.left + geom.t + placed.right) / 2.0;
            Some(Grasp {
                sample: sample.id(views),
                approach,
                closing,
                axis: vertical,
                centre: p + to_camera * Vector3::new(surface, middle, 0.0),
                grasp_depth: placed.bite - surface,
                width: hi - lo,
                antipodal: antipodal(&between, config),
            })
        })
        .collect()
}

/// A free placement: the fingertips' depth past the sample and the two
/// fingers' outer lateral positions (left finger [left, left + t], right
/// finger [right, right + t]).
struct Placement {
    bite: f64,
    left: f64,
    right: f64,
}

/// GPD's finger placements at `bite`: None where the hand's base meets a
/// point (one closer than bite - depth) or nothing lies in front of the
/// fingertips; else which of the placements have both fingers free.
fn free_placements(
    pts: &[(Vector3<f64>, Vector3<f64>)],
    bite: f64,
    geom: &HandGeometry,
    count: usize,
) -> Option<Vec<(f64, f64, bool)>> {
    let bottom = bite - geom.depth;
    let mut in_reach = Vec::new();
    for (q, _) in pts {
        if q.x < bite {
            if q.x < bottom {
                return None;
            }
            in_reach.push(q.y);
        }
    }
    if in_reach.is_empty() {
        return None;
    }
    let free = |x0: f64| !in_reach.iter().any(|&y| y > x0 && y < x0 + geom.t);
    Some(
        (0..count)
            .map(|k| {
                let right = (geom.outer - geom.t) * k as f64 / (count - 1) as f64;
                let left = right - geom.outer + geom.t;
                (left, right, free(left) && free(right))
            })
            .collect(),
    )
}

/// The middle free placement at the first bite, pushed onto the object
/// while it stays free (GPD's deepen_hand).
fn place_hand(
    pts: &[(Vector3<f64>, Vector3<f64>)],
    geom: &HandGeometry,
    config: &PasPlattConfig,
    above_support: impl Fn(f64, f64, f64) -> bool,
) -> Option<Placement> {
    let count = config.num_finger_placements;
    let first = free_placements(pts, config.init_bite, geom, count)?;
    let free: Vec<usize> = (0..count)
        .filter(|&k| first[k].2 && above_support(config.init_bite, first[k].0, first[k].1))
        .collect();
    let k = *free.get(free.len().div_ceil(2).checked_sub(1)?)?;
    let (left, right, _) = first[k];
    let mut bite = config.init_bite;
    while bite + config.deepen_step <= geom.depth + 1e-9 {
        match free_placements(pts, bite + config.deepen_step, geom, count) {
            Some(next) if next[k].2 && above_support(bite + config.deepen_step, left, right) => {
                bite += config.deepen_step
            }
            _ => break,
        }
    }
    Some(Placement { bite, left, right })
}

/// (min, max) of the values; (inf, -inf) when there are none.
fn extent(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    })
}

/// GPD's antipodal test on the points between the fingers (hand frame:
/// x approach, y closing, z vertical).
fn antipodal(points: &[&(Vector3<f64>, Vector3<f64>)], config: &PasPlattConfig) -> Antipodal {
    if points.is_empty() {
        return Antipodal::No;
    }
    let cos_cone = config.friction_deg.to_radians().cos();
    let (lo, hi) = extent(points.iter().map(|(q, _)| q.y));
    let left: Vec<&Vector3<f64>> = points
        .iter()
        .filter(|(q, n)| q.y < lo + config.extremal_thresh && -n.y > cos_cone)
        .map(|(q, _)| q)
        .collect();
    let right: Vec<&Vector3<f64>> = points
        .iter()
        .filter(|(q, n)| q.y > hi - config.extremal_thresh && n.y > cos_cone)
        .map(|(q, _)| q)
        .collect();
    if left.is_empty() && right.is_empty() {
        return Antipodal::No;
    }
    if left.is_empty() || right.is_empty() {
        return Antipodal::Half;
    }
    // Where both sides' contacts overlap, along the approach and the vertical.
    let range = |pts: &[&Vector3<f64>], k: usize| extent(pts.iter().map(|q| q[k]));
    let overlap = |k: usize| {
        let (a, b) = (range(&left, k), range(&right, k));
        (a.0.max(b.0), a.1.min(b.1))
    };
    let (x, z) = (overlap(0), overlap(2));
    let inside = |pts: &[&Vector3<f64>]| {
        pts.iter()
            .filter(|q| q.x >= x.0 && q.x <= x.1 && q.z >= z.0 && q.z <= z.1)
            .count()
    };
    if inside(&left) >= config.min_viable && inside(&right) >= config.min_viable {
        Antipodal::Full
    } else {
        Antipodal::Half
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on a wall at lateral `y` with outward normal along `sign` y.
    fn wall(y: f64, sign: f64) -> Vec<(Vector3<f64>, Vector3<f64>)> {
        let mut pts = Vec::new();
        for i in 0..5 {
            for j in 0..5 {
                let q = Vector3::new(0.005 * i as f64, y, 0.004 * j as f64 - 0.008);
                pts.push((q, Vector3::new(0.0, sign, 0.0)));
            }
        }
        pts
    }

    fn verdict(pts: &[(Vector3<f64>, Vector3<f64>)]) -> Antipodal {
        let refs: Vec<&(Vector3<f64>, Vector3<f64>)> = pts.iter().collect();
        antipodal(&refs, &PasPlattConfig::default())
    }

    #[test]
    fn two_facing_walls_are_full_one_is_half_a_top_is_none() {
        let both: Vec<_> = wall(-0.02, -1.0)
            .into_iter()
            .chain(wall(0.02, 1.0))
            .collect();
        assert_eq!(verdict(&both), Antipodal::Full);
        // The walls' normals 30 deg off the closing direction: outside the 20 deg cone.
        let tilted: Vec<_> = both
            .iter()
            .map(|(q, n)| {
                (
                    *q,
                    Vector3::new(
                        -(30f64.to_radians().sin()),
                        n.y * 30f64.to_radians().cos(),
                        0.0,
                    ),
                )
            })
            .collect();
        assert_eq!(verdict(&tilted), Antipodal::No);
        // One wall seen, the other side a top face (normal towards the hand).
        let one: Vec<_> = wall(-0.02, -1.0)
            .into_iter()
            .chain(
                wall(0.02, 1.0)
                    .into_iter()
                    .map(|(q, _)| (q, Vector3::new(-1.0, 0.0, 0.0))),
            )
            .collect();
        assert_eq!(verdict(&one), Antipodal::Half);
        // Facing walls that do not overlap along the approach.
        let apart: Vec<_> = wall(-0.02, -1.0)
            .into_iter()
            .chain(
                wall(0.02, 1.0)
                    .into_iter()
                    .map(|(q, n)| (q + Vector3::new(0.03, 0.0, 0.0), n)),
            )
            .collect();
        assert_eq!(verdict(&apart), Antipodal::Half);
    }
}
