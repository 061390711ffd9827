//! Stage 2, the parallel test (paper, "Finding two boundary lines",
//! criterion 3): the segment's boundary points E_s on each side of c (where each finger meets the
//! segment's border across the finger's width) are kept where a colour edge or
//! a depth edge lies within a pixel or two (equations (level) and (rs): E_v),
//! one line l+ / l- is fitted per side, and the handle is rejected when the
//! lines are not parallel within theta_r or a side has too few points.

use super::cloud::Cloud;
use super::config::DetectorConfig;
use super::edges::Edges;
use super::gap::GapHypothesis;
use super::handle::{LocalBox, pixels_in_box};
use super::support::Support;
use crate::geometry::line::{Line2, fit_line_robust};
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

/// E_s: on each side (+a, -a), in each one-pixel bin along f, the pixel of
/// the object a closing finger meets first: the outermost along a of the
/// object's points between the free gaps stage 1 found, down to where the
/// fingers reach (its silhouette seen along the approach). Among points
/// within a millimetre of the outermost, the highest: the edge the camera sees.
fn silhouette(
    cloud: &Cloud,
    h: &GapHypothesis,
    support: Option<&Support>,
    hand: &GripperModel,
    config: &DetectorConfig,
) -> [Vec<Option<(f64, usize)>>; 2] {
    let (w, hgt) = (cloud.width, cloud.height);
    let half_len = config.boundary_half_length * hand.finger_width;
    let bin = (h.frame.center.z / cloud.intrinsics.fx).max(1e-4);
    let bins = (2.0 * half_len / bin).ceil() as usize + 1;
    let inner = h.width / 2.0;
    let column = LocalBox::new(
        (-inner, inner),
        (-half_len, half_len),
        (
            h.top - h.grasp_depth.max(config.min_grasp_depth),
            h.top + 1e-3,
        ),
    );
    let object: Vec<(usize, nalgebra::Vector3<f64>)> = pixels_in_box(cloud, &h.frame, &column)
        .into_iter()
        .filter(|&(i, _)| {
            let (u, v) = (i % w, i / w);
            let inside = u > 0 && v > 0 && u + 1 < w && v + 1 < hgt; // the image border is no edge
            inside
                && support.is_none_or(|sp| !sp.holds_point(&cloud.point(i).cast::<f64>(), config))
        })
        .collect();
    let slot = |q: &nalgebra::Vector3<f64>| (((q.y + half_len) / bin) as usize).min(bins - 1);
    let mut outermost = [vec![f64::MIN; bins], vec![f64::MIN; bins]];
    for (_, q) in &object {
        let side = usize::from(q.x < 0.0);
        let o = &mut outermost[side][slot(q)];
        *o = o.max(q.x.abs());
    }
    let mut chosen: [Vec<Option<(f64, usize)>>; 2] = [vec![None; bins], vec![None; bins]];
    for &(i, q) in &object {
        let side = usize::from(q.x < 0.0);
        let k = slot(&q);
        if q.x.abs() >= outermost[side][k] - 1e-3 && chosen[side][k].is_none_or(|(z, _)| q.z > z) {
            chosen[side][k] = Some((q.z, i));
        }
    }
    chosen
}

/// A line fitted in the handle's surface ((phi, alpha), m), as it appears in
/// the image at the handle's top.
fn image_line(fit: &Line2, h: &GapHypothesis, k: &crate::sensor::Intrinsics) -> Line2 {
    let pixel = |p: [f64; 2]| {
        let local = nalgebra::Vector3::new(p[1], p[0], h.top);
        k.pixel(&h.frame.to_camera(local))
    };
    let (start, end) = (pixel(fit.start), pixel(fit.end));
    let d = nalgebra::Vector2::new(end[0] - start[0], end[1] - start[1]);
    let u = d.try_normalize(1e-12).unwrap_or(nalgebra::Vector2::x());
    Line2 {
        point: pixel(fit.point),
        direction: [u.x, u.y],
        start,
        end,
        rms: fit.rms * k.fx / h.frame.center.z.max(1e-3),
        points: fit.points,
    }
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
    /// Angle between the closing axis and the normal of the lines' mean
    /// direction, in the image (deg; the paper's Fig. 3b), when both exist.
    pub axis_deg: Option<f64>,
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

/// Criterion 3 for one hypothesis. `support` keeps the table's points out
/// of the object's silhouette.
pub fn boundary_lines(
    cloud: &Cloud,
    edges: &Edges,
    h: &GapHypothesis,
    support: Option<&Support>,
    hand: &GripperModel,
    config: &DetectorConfig,
) -> BoundaryLines {
    let (w, hgt) = (cloud.width, cloud.height);
    let chosen = silhouette(cloud, h, support, hand, config);
    let mut sides: [Side; 2] = Default::default();
    // The kept E_s in the handle's surface: (phi, alpha), metres.
    let mut metric: [Vec<[f64; 2]>; 2] = Default::default();
    let outward_img = h.frame.closing_in_image(&cloud.intrinsics);
    for side in 0..2 {
        let sign = if side == 0 { 1.0 } else { -1.0 };
        for &(_, i) in chosen[side].iter().flatten() {
            sides[side].boundary_points += 1;
            // (level): L_i = 1 when a colour or depth edge corresponds to e_s;
            // (rs): E_v keeps that edge point.
            let Some(e) = corresponding_edge(edges, w, hgt, i, outward_img * sign, config) else {
                continue;
            };
            sides[side].kept.push([(e % w) as f64, (e / w) as f64]);
            let q = h.frame.local(cloud.point(i).cast::<f64>());
            metric[side].push([q.y, q.x]);
        }
    }
    // Each line is fitted to the silhouette points in the handle's surface
    // (phi, alpha), where points the camera sees at different heights do not
    // shift as they do in the image, then drawn into the image at the top.
    let px_per_m = cloud.intrinsics.fx / h.frame.center.z.max(1e-3);
    for (side, pts) in sides.iter_mut().zip(&metric) {
        if pts.len() >= config.min_line_points
            && let Some(fit) = fit_line_robust(pts, config.line_outlier_px / px_per_m)
        {
            side.line = Some(image_line(&fit, h, &cloud.intrinsics));
        }
        if !pts.is_empty() {
            let mut a: Vec<f64> = pts.iter().map(|p| p[1]).collect();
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
    let axis_deg = sides[0].line.zip(sides[1].line).map(|(p, m)| {
        let (_, a_axis) = super::cost::line_features(&p, &m, outward_img);
        a_axis.asin().to_degrees()
    });
    let reason = match (angle_deg, axis_deg) {
        (Some(angle), _) if angle > config.parallel_max_deg => Some(format!(
            "boundary lines {angle:.1} deg apart (theta_r = {})",
            config.parallel_max_deg
        )),
        (_, Some(axis)) if axis > config.axis_max_deg => Some(format!(
            "closing axis {axis:.1} deg off the lines' normal (at most {})",
            config.axis_max_deg
        )),
        (Some(_), _) => None,
        (None, _) => {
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
        axis_deg,
        pass_parallel,
        reason,
    }
}
