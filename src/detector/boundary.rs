//! Stage 2, the parallel test (paper, "Finding two boundary lines",
//! criterion 3): the segment's boundary points E_s on each side of c (where each finger meets the
//! segment's border across the finger's width) are kept where a colour edge or
//! a depth edge lies within a pixel or two (equations (level) and (rs): E_v),
//! one line l+ / l- is fitted per side, and the handle is rejected when the
//! lines are not parallel within theta_r or a side has too few points.

use super::cloud::{Cloud, same_surface};
use super::config::DetectorConfig;
use super::edges::Edges;
use super::gap::GapHypothesis;
use super::segments::Segment;
use crate::geometry::line::{Line2, fit_line};
use crate::gripper::GripperModel;

/// The edge point that corresponds to boundary point `i`: the first colour or
/// depth edge met looking from `i` within `edge_radius_px` either way along
/// the closing axis, or up to `edge_search_px` outwards (a curved surface's
/// segment ends before its silhouette).
fn corresponding_edge(
    edges: &Edges,
    w: usize,
    h: usize,
    i: usize,
    outward: nalgebra::Vector2<f64>,
    config: &DetectorConfig,
) -> Option<usize> {
    let (u, v) = ((i % w) as f64, (i / w) as f64);
    let at = |k: f64| {
        let (x, y) = ((u + outward.x * k).round(), (v + outward.y * k).round());
        (x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h)
            .then(|| y as usize * w + x as usize)
    };
    let is_edge = |j: usize| edges.color[j] || edges.depth[j] != 0;
    let near = config.edge_radius_px as i64;
    let steps = (0..=near)
        .flat_map(|k| [k, -k])
        .chain(near + 1..=config.edge_search_px as i64);
    steps.filter_map(|k| at(k as f64)).find(|&j| is_edge(j))
}

/// The boundary evidence on one side of the handle.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Side {
    /// |E_s|: segment boundary points in the side's strip.
    pub boundary_points: usize,
    /// E_v: the colour or depth edge points that correspond to them, as pixels (u, v).
    pub kept: Vec<[f64; 2]>,
    /// Their median position along a (m, from c): where this finger touches.
    pub contact: Option<f64>,
    /// l: the line fitted through E_v, when there are enough points.
    pub line: Option<Line2>,
}

/// Criterion 3's findings for one hypothesis.
#[derive(Clone, Debug, PartialEq)]
pub struct BoundaryLines {
    /// The side along +a (l+), then along -a (l-).
    pub sides: [Side; 2],
    /// Angle between l+ and l- (deg), when both exist.
    pub angle_deg: Option<f64>,
    /// Criterion 3's verdict (true when the stage is switched off).
    pub pass_parallel: bool,
    /// Why it failed, when it did.
    pub reason: Option<String>,
}

impl BoundaryLines {
    pub fn lines(&self) -> Option<(Line2, Line2)> {
        Some((self.sides[0].line?, self.sides[1].line?))
    }
}

pub fn boundary_lines(
    cloud: &Cloud,
    segment: &Segment,
    edges: &Edges,
    h: &GapHypothesis,
    hand: &GripperModel,
    config: &DetectorConfig,
) -> BoundaryLines {
    let (w, hgt) = (cloud.width, cloud.height);
    let half_len = config.boundary_half_length * hand.finger_width;
    // E_s: on each side, the boundary point a closing finger meets first,
    // i.e. the outermost along +a or -a, in each one-pixel-wide bin along f.
    let bin = (h.frame.center.z / cloud.intrinsics.fx).max(1e-4);
    let bins = (2.0 * half_len / bin).ceil() as usize + 1;
    let mut outermost: [Vec<Option<(f64, usize)>>; 2] = [vec![None; bins], vec![None; bins]];
    for &i in &segment.boundary {
        let i = i as usize;
        let (u, v) = (i % w, i / w);
        if u == 0 || v == 0 || u + 1 == w || v + 1 == hgt {
            continue; // the image border is no object edge
        }
        let q = h.frame.local(cloud.points[i].cast::<f64>());
        // Sides are taken about the segment's own middle; interior boundary
        // (holes) near it belongs to neither.
        let alpha = q.x - h.segment_middle;
        if q.y.abs() > half_len || alpha.abs() < h.segment_width / 4.0 {
            continue;
        }
        let side = usize::from(alpha < 0.0);
        let slot = &mut outermost[side][((q.y + half_len) / bin) as usize];
        if slot.is_none_or(|(best, _)| alpha.abs() > best) {
            *slot = Some((alpha.abs(), i));
        }
    }
    let mut sides: [Side; 2] = Default::default();
    let mut alphas: [Vec<f64>; 2] = Default::default();
    let outward_img = h.frame.closing_in_image(&cloud.intrinsics);
    for side in 0..2 {
        let sign = if side == 0 { 1.0 } else { -1.0 };
        for &(_, i) in outermost[side].iter().flatten() {
            sides[side].boundary_points += 1;
            // (level): L_i = 1 when a colour or depth edge corresponds to e_s;
            // (rs): E_v keeps that edge point.
            let Some(e) = corresponding_edge(edges, w, hgt, i, outward_img * sign, config) else {
                continue;
            };
            sides[side].kept.push([(e % w) as f64, (e / w) as f64]);
            // The finger touches the object's outermost point: the edge point
            // when it lies on the object's surface, else e_s.
            let (zs, ze) = (cloud.points[i].z, cloud.points[e].z);
            let at = if ze.is_finite() && same_surface(zs, ze, config.depth_edge_ratio) {
                e
            } else {
                i
            };
            alphas[side].push(h.frame.local(cloud.points[at].cast::<f64>()).x);
        }
    }
    for (side, mut a) in sides.iter_mut().zip(alphas) {
        if a.len() >= config.min_line_points {
            side.line = fit_line(&side.kept);
        }
        if !a.is_empty() {
            a.sort_by(f64::total_cmp);
            side.contact = Some(a[a.len() / 2]);
        }
    }
    let angle_deg = match (sides[0].line, sides[1].line) {
        (Some(p), Some(m)) => Some(
            p.direction()
                .dot(&m.direction())
                .abs()
                .min(1.0)
                .acos()
                .to_degrees(),
        ),
        _ => None,
    };
    let reason = match angle_deg {
        Some(angle) if angle > config.parallel_max_deg => Some(format!(
            "boundary lines {angle:.1} deg apart (theta_r = {})",
            config.parallel_max_deg
        )),
        Some(_) => None,
        None => {
            let few = |s: &Side| s.line.is_none().then_some(s.kept.len());
            let (plus, minus) = (few(&sides[0]), few(&sides[1]));
            Some(format!(
                "too few boundary points for a line (l+: {}, l-: {}; need {})",
                plus.map_or("ok".into(), |n| n.to_string()),
                minus.map_or("ok".into(), |n| n.to_string()),
                config.min_line_points
            ))
        }
    };
    let pass_parallel = reason.is_none() || !config.stages.parallel;
    BoundaryLines {
        sides,
        angle_deg,
        pass_parallel,
        reason,
    }
}
