//! Stage 1, the gap test (paper, "Finding The Gap", criterion 1: g > t):
//! grasp hypotheses, checked for the whole hand theta = (l, t, w, d) and its
//! palm as Pas & Platt's hand search does: both fingers fit a free gap, the
//! object between them fits the opening, the fingers reach past the object's
//! widest part (or down to the support), and neither the fingers nor the
//! palm enter the support's half-space or the cloud. Segments on the support
//! get no hypotheses.
//! The Darboux frame of a segment is (normal, PCA major, PCA minor); both
//! in-plane axes are tried as the closing axis a, at several centres along the
//! segment. The region examined is scaled by the segment's own width along a
//! (not a fixed-radius sphere), and a hypothesis holds when that width fits
//! the opening d and, on both sides, the slab a finger of thickness t and
//! width w would go down is free of points.

use super::cloud::Cloud;
use super::config::DetectorConfig;
use super::handle::{
    HandleFrame, LocalBox, UnseenColumns, count_in_box, for_each_in_box, unseen_fraction,
};
use super::segments::Segment;
use super::support::{Support, structure};
use crate::gripper::GripperModel;
use nalgebra::Vector3;

/// A stage-1 hypothesis: where the fingers would close, and what the gap test found.
#[derive(Clone, Debug, PartialEq)]
pub struct GapHypothesis {
    pub segment: u32,
    pub frame: HandleFrame,
    /// The span along a the fingers must straddle at c (m): from the free gap
    /// on one side to the free gap on the other.
    pub width: f64,
    /// The segment's own width along a at c (m), and where its middle lies
    /// along a (m from c): the boundary lines are sought around it.
    pub segment_width: f64,
    pub segment_middle: f64,
    /// The top of the handle region along n (m, relative to c).
    pub top: f64,
    /// How far the fingers can reach below the top before meeting a point or
    /// coming within `support_clearance` of the support (m), at most l and
    /// at most the depth of the try that found it (see [`examine_gap`]).
    pub grasp_depth: f64,
    /// How far they must reach: past the object's widest part (+ margin), at
    /// least `min_grasp_depth`; less when the support comes first; infinite
    /// where a side widens out of view and the support is out of reach (m).
    pub required_depth: f64,
    /// Points in the palm at the grasp pose, or usize::MAX when the palm
    /// would enter the support.
    pub palm_points: usize,
    /// Share of each finger's slab at the grasp (+a, -a) hidden behind observed surfaces.
    pub unseen: [f64; 2],
    /// width + 2 opening_clearance <= d.
    pub fits_opening: bool,
    /// Points found in the finger slabs above the handle's top, per side (+a, -a);
    /// 1 on a side where no free gap was found at all.
    pub blocked_points: [usize; 2],
    /// Criterion 1's verdict (true when the stage is switched off).
    pub pass_gap: bool,
}

impl GapHypothesis {
    /// Why the gap test fails, in words; None is criterion 1's verdict "passes".
    pub fn reason(&self, gap_noise_points: usize, max_unseen_fraction: f64) -> Option<String> {
        let blocked = |n: usize| n > gap_noise_points;
        if self.blocked_points.contains(&usize::MAX) {
            Some("gap: no free gap for a finger beside the object within the opening".into())
        } else if !self.fits_opening {
            Some(format!(
                "gap: the object ({:.3} m) does not fit the opening",
                self.width
            ))
        } else if blocked(self.blocked_points[0]) || blocked(self.blocked_points[1]) {
            Some(format!(
                "gap: finger slabs blocked ({} / {} points)",
                self.blocked_points[0], self.blocked_points[1]
            ))
        } else if self.unseen.iter().any(|&u| u > max_unseen_fraction) {
            Some(format!(
                "gap: finger slabs {:.0} % / {:.0} % unseen",
                100.0 * self.unseen[0],
                100.0 * self.unseen[1]
            ))
        } else if self.palm_points == usize::MAX {
            Some("gap: the palm would enter the support".into())
        } else if blocked(self.palm_points) {
            Some(format!("gap: {} points in the palm", self.palm_points))
        } else if self.required_depth.is_infinite() {
            Some(format!(
                "gap: a side widens out of view; the fingers reach {:.3} m, not the support",
                self.grasp_depth
            ))
        } else if self.grasp_depth < self.required_depth || self.grasp_depth <= 0.0 {
            Some(format!(
                "gap: the fingers reach {:.3} m, {:.3} m needed (past the widest part)",
                self.grasp_depth, self.required_depth
            ))
        } else {
            None
        }
    }
}

/// A segment seen along one closing axis: a (in the segment's surface),
/// f = n x a, and each of its points' (phi, alpha, nu) from the centroid
/// (along f, a and n), shared by the hypotheses at every centre on the axis.
struct AxisView {
    closing: Vector3<f64>,
    finger: Vector3<f64>,
    coords: Vec<[f64; 3]>,
}

impl AxisView {
    /// None where `closing` is (nearly) the segment's normal.
    fn new(cloud: &Cloud, seg: &Segment, closing: Vector3<f64>) -> Option<AxisView> {
        let closing = (closing - seg.normal * closing.dot(&seg.normal)).try_normalize(1e-9)?;
        let finger = seg.normal.cross(&closing);
        let coords = seg
            .pixels
            .iter()
            .map(|&i| {
                let d = cloud.point(i as usize).cast::<f64>() - seg.centroid;
                [d.dot(&finger), d.dot(&closing), d.dot(&seg.normal)]
            })
            .collect();
        Some(AxisView {
            closing,
            finger,
            coords,
        })
    }

    /// The strip where the fingers would touch, |phi - s| <= w / 2: its
    /// point count, its extent along a and its top along n.
    fn strip(&self, s: f64, half_w: f64) -> (usize, (f64, f64), f64) {
        let start = (0, (f64::MAX, f64::MIN), f64::MIN);
        self.coords
            .iter()
            .filter(|[phi, _, _]| (phi - s).abs() <= half_w)
            .fold(start, |(n, (lo, hi), top), &[_, alpha, nu]| {
                (n + 1, (lo.min(alpha), hi.max(alpha)), top.max(nu))
            })
    }
}

/// Centres along f: one in the middle of a short segment, else `count` spread
/// so that each strip stays on the segment.
fn centre_offsets(extent: (f64, f64), finger_width: f64, count: usize) -> Vec<f64> {
    let span = extent.1 - extent.0;
    if span <= finger_width || count == 1 {
        return vec![(extent.0 + extent.1) / 2.0];
    }
    let usable = span - finger_width;
    (0..count)
        .map(|k| extent.0 + finger_width / 2.0 + usable * k as f64 / (count - 1) as f64)
        .collect()
}

/// All stage-1 hypotheses of a frame (every candidate when the gap stage is
/// off): none on segments that lie on the support or are fixed structure
/// (a bin's walls), nor closer to the support than `min_object_height`.
pub fn gap_hypotheses(
    cloud: &Cloud,
    segments: &[Segment],
    support: Option<&Support>,
    hand: &GripperModel,
    config: &DetectorConfig,
) -> Vec<GapHypothesis> {
    gap_hypotheses_on(cloud, segments, support, hand, config, false)
}

/// [`gap_hypotheses`], the segments spread over rayon's current pool when
/// `parallel`: the same hypotheses in the same order either way.
pub(crate) fn gap_hypotheses_on(
    cloud: &Cloud,
    segments: &[Segment],
    support: Option<&Support>,
    hand: &GripperModel,
    config: &DetectorConfig,
    parallel: bool,
) -> Vec<GapHypothesis> {
    let fixed = structure(cloud, segments, config);
    let of_segment = |k: usize| {
        let seg = &segments[k];
        let mut out = Vec::new();
        if fixed[k] || support.is_some_and(|s| s.holds(cloud, seg, config)) {
            return out;
        }
        let axes = [
            (seg.minor, seg.major, seg.major_extent),
            (seg.major, seg.minor, seg.minor_extent),
        ];
        for (closing, along, extent) in axes {
            let Some(view) = AxisView::new(cloud, seg, closing) else {
                continue;
            };
            for s in centre_offsets(extent, hand.finger_width, config.centres_per_axis) {
                let Some(h) = hypothesis_in(cloud, seg, &view, along * s, support, hand, config)
                else {
                    continue;
                };
                if support.is_some_and(|sp| sp.height(&h.frame.center) < config.min_object_height) {
                    continue;
                }
                if h.pass_gap || !config.stages.gap {
                    out.push(GapHypothesis {
                        pass_gap: h.pass_gap || !config.stages.gap,
                        ..h
                    });
                }
            }
        }
        out
    };
    super::ordered_map(parallel, segments.len(), of_segment)
        .into_iter()
        .flatten()
        .collect()
}

/// The hypothesis on `seg` with closing axis `closing` (in the segment's
/// surface) whose finger strip passes `offset` from the centroid; None when
/// the strip holds too few of the segment's points.
pub fn hypothesis_at(
    cloud: &Cloud,
    seg: &Segment,
    closing: Vector3<f64>,
    offset: Vector3<f64>,
    support: Option<&Support>,
    hand: &GripperModel,
    config: &DetectorConfig,
) -> Option<GapHypothesis> {
    let view = AxisView::new(cloud, seg, closing)?;
    hypothesis_in(cloud, seg, &view, offset, support, hand, config)
}

/// [`hypothesis_at`] with the closing axis's view of the segment made.
fn hypothesis_in(
    cloud: &Cloud,
    seg: &Segment,
    view: &AxisView,
    offset: Vector3<f64>,
    support: Option<&Support>,
    hand: &GripperModel,
    config: &DetectorConfig,
) -> Option<GapHypothesis> {
    let (closing, finger) = (view.closing, view.finger);
    let s = offset.dot(&finger);
    let (count, (lo, hi), top) = view.strip(s, hand.finger_width / 2.0);
    if count < config.min_line_points.max(3) {
        return None;
    }
    let center = seg.centroid + finger * s + closing * ((lo + hi) / 2.0);
    let frame = HandleFrame {
        center,
        closing,
        finger,
        normal: seg.normal,
    };
    Some(examine_gap(
        cloud,
        seg.id,
        frame,
        hi - lo,
        top,
        support,
        hand,
        config,
    ))
}

/// The region beside the object on one side where a free gap is sought
/// `depth` down: from the segment's edge out to `reach` (+ a finger and its
/// margin) along a, the finger's width along f, and from `depth` below the
/// top to a finger length above it. `(edge, reach, sign)` as in [`gap_start`].
fn gap_region(
    (edge, reach, sign): (f64, f64, f64),
    (top, depth): (f64, f64),
    hand: &GripperModel,
    config: &DetectorConfig,
) -> LocalBox {
    let need = hand.finger_thickness + config.gap_margin;
    let alpha = if sign > 0.0 {
        (edge, edge + reach + need)
    } else {
        (-edge - reach - need, -edge)
    };
    let half_w = hand.finger_width / 2.0;
    LocalBox::new(
        alpha,
        (-half_w, half_w),
        (top - depth, top + hand.finger_length),
    )
}

/// Where the free gap beside the object starts on one side, searching outwards
/// from the segment's edge: the first run of `t + gap_margin` along a where a
/// finger could go down at least `depth` without meeting a point.
/// Points passed on the way (the object's own sides, creases) are the object.
/// `(edge, reach, sign)`: where the segment ends along a, how far beyond it
/// to look, and on which side (+1 along +a, -1 along -a). `beside`: the
/// object points of that side's region at least `depth` down (a deeper
/// region's points: those below `depth` are passed over here).
#[allow(clippy::too_many_arguments)]
fn gap_start(
    cloud: &Cloud,
    frame: &HandleFrame,
    beside: &[Vector3<f64>],
    (edge, reach, sign): (f64, f64, f64),
    (top, depth): (f64, f64),
    hand: &GripperModel,
    config: &DetectorConfig,
) -> Option<f64> {
    let half_w = hand.finger_width / 2.0;
    let need = hand.finger_thickness + config.gap_margin;
    let bin = (frame.center.z / cloud.intrinsics.fx).max(1e-3);
    let bins = ((reach + need) / bin).ceil() as usize + 1;
    let region = gap_region((edge, reach, sign), (top, depth), hand, config);
    let mut occupied = vec![0usize; bins];
    for q in beside.iter().filter(|q| q.z >= region.lo.z) {
        let k = ((q.x.abs() - edge) / bin).max(0.0) as usize;
        occupied[k.min(bins - 1)] += 1;
    }
    // Unseen space is not free: a bin whose column below the top lies more
    // than `max_unseen_fraction` behind observed surfaces is no gap, so the
    // finger is placed beyond the object's shadow where the opening allows.
    // Computed only for bins a free run reaches (the projection is the cost).
    let mut columns = UnseenColumns::new(
        frame,
        &LocalBox::new((0.0, bin), (-half_w, half_w), (top - depth, top)),
        0.005,
    );
    let mut is_hidden = |k: usize| {
        let a = edge + k as f64 * bin;
        let column = if sign > 0.0 {
            (a, a + bin)
        } else {
            (-a - bin, -a)
        };
        let (margin, share) = (config.unseen_margin, config.max_unseen_fraction);
        columns.exceeds(cloud, column, margin, share)
    };
    let mut hidden: Vec<Option<bool>> = vec![None; bins];
    let run = (need / bin).ceil() as usize;
    let max_start = ((reach / bin).floor() as usize).min(bins.saturating_sub(run));
    (0..=max_start)
        .find(|&k| {
            occupied[k..k + run].iter().sum::<usize>() <= config.gap_noise_points
                && (k..k + run).all(|j| !*hidden[j].get_or_insert_with(|| is_hidden(j)))
        })
        .map(|k| edge + k as f64 * bin)
}

/// The points in a box that are not the support: the support is solid
/// below its plane and is dealt with as such, not as points.
fn object_points(
    cloud: &Cloud,
    frame: &HandleFrame,
    b: &LocalBox,
    support: Option<&Support>,
    config: &DetectorConfig,
) -> Vec<Vector3<f64>> {
    let mut pts = Vec::new();
    for_each_in_box(cloud, frame, b, |_, q| {
        if support.is_none_or(|sp| !sp.holds_point(&frame.to_camera(q), config)) {
            pts.push(q);
        }
    });
    pts
}

/// Criterion 1 for one centre and closing axis, at the deepest grasp that
/// passes: the free gaps are sought where the fingers can go their full
/// length l down (or to the support), then `depth_step` shallower each try,
/// down to `min_grasp_depth`. The deepest grasp holds best; noise on the
/// object's sides cannot stop fingers placed beside all of them; a shallower
/// one may keep the fingers out of space the camera cannot see. Each try
/// also asks the fingers to reach past the object's widest part. When none
/// passes, the deepest try says why (what stops a good grasp).
#[allow(clippy::too_many_arguments)]
pub fn examine_gap(
    cloud: &Cloud,
    segment: u32,
    frame: HandleFrame,
    width: f64,
    top: f64,
    support: Option<&Support>,
    hand: &GripperModel,
    config: &DetectorConfig,
) -> GapHypothesis {
    let view = (frame, width, top);
    examine_gap_tries(cloud, segment, view, support, hand, config, false)
}

/// [`examine_gap`]; with `explain_every_try`, each try is measured in full
/// even when only its verdict is used (the same result, more slowly: what
/// the tests hold the quick tries to).
fn examine_gap_tries(
    cloud: &Cloud,
    segment: u32,
    (frame, width, top): (HandleFrame, f64, f64),
    support: Option<&Support>,
    hand: &GripperModel,
    config: &DetectorConfig,
    explain_every_try: bool,
) -> GapHypothesis {
    // Each side's region for the deepest try holds every shallower try's:
    // its points are gathered once, each try takes those it reaches.
    let reach = (hand.max_opening - width).max(0.0);
    let beside = [1.0, -1.0].map(|sign| {
        let region = gap_region(
            (width / 2.0, reach, sign),
            (top, hand.finger_length),
            hand,
            config,
        );
        object_points(cloud, &frame, &region, support, config)
    });
    let mut at_gaps = None;
    // Only the deepest try's failure is reported; any other try is wanted
    // only when it passes, so it stops at the first criterion that fails.
    let mut at = |depth: f64, explain: bool| {
        examine_gap_at(
            cloud,
            segment,
            (frame, &beside, &mut at_gaps),
            width,
            (top, depth),
            support,
            hand,
            config,
            explain,
        )
    };
    let deepest = at(hand.finger_length, true).expect("an explained try is always returned");
    if deepest.pass_gap {
        return deepest;
    }
    let mut passing = |depth: f64| at(depth, explain_every_try).filter(|h| h.pass_gap);
    let mut depth = hand.finger_length - config.depth_step;
    while depth > config.min_grasp_depth + 1e-9 {
        if let Some(h) = passing(depth) {
            return h;
        }
        depth -= config.depth_step;
    }
    passing(config.min_grasp_depth.min(hand.finger_length)).unwrap_or(deepest)
}

/// What the tries of one hypothesis that find the same free gaps share:
/// the finger slabs' findings and the required depth, which depend on the
/// gaps and not on how deep the try sought them.
struct AtGaps {
    /// Where the free gaps start (+a, -a), m from the centre before it moved between them.
    gaps: (f64, f64),
    slabs: (f64, [usize; 2]),
    required_depth: f64,
}

/// Criterion 1 with the free gaps sought `depth` down: a free gap of at least
/// t (+ margin) on both sides, the object between them no wider than d.
/// With `explain`, the hypothesis whatever its verdict; without, only one
/// that passes: the criteria are then tested cheapest first, and the first
/// that fails ends the try (None), so its costly ones (the unseen share,
/// the palm's points) are measured only for a try that could pass.
#[allow(clippy::too_many_arguments)]
fn examine_gap_at(
    cloud: &Cloud,
    segment: u32,
    (frame, beside, at_gaps): (HandleFrame, &[Vec<Vector3<f64>>; 2], &mut Option<AtGaps>),
    width: f64,
    (top, depth): (f64, f64),
    support: Option<&Support>,
    hand: &GripperModel,
    config: &DetectorConfig,
    explain: bool,
) -> Option<GapHypothesis> {
    // How far out a gap may start and still leave the fingers within d.
    let reach = (hand.max_opening - width).max(0.0);
    let start = |side: usize| {
        gap_start(
            cloud,
            &frame,
            &beside[side],
            (width / 2.0, reach, [1.0, -1.0][side]),
            (top, depth),
            hand,
            config,
        )
    };
    let plus = start(0);
    if plus.is_none() && !explain {
        return None;
    }
    let starts = [plus, start(1)];
    let (Some(plus), Some(minus)) = (starts[0], starts[1]) else {
        return explain.then(|| no_free_gap(segment, frame, width, top, starts, config));
    };
    // Centre the handle between the two gaps; the span between them is what the fingers straddle.
    let frame = HandleFrame {
        center: frame.center + frame.closing * ((plus - minus) / 2.0),
        ..frame
    };
    let span = plus + minus;
    let inner = span / 2.0;
    let fits_opening = span + 2.0 * config.opening_clearance <= hand.max_opening;
    if !fits_opening && !explain {
        return None;
    }
    let shared = match at_gaps.take() {
        Some(s) if s.gaps == (plus, minus) => s,
        _ => AtGaps {
            gaps: (plus, minus),
            slabs: finger_slabs(cloud, &frame, (inner, top), support, hand, config),
            required_depth: required_depth(cloud, &frame, inner, top, support, hand, config),
        },
    };
    let ((free_depth, blocked_points), mut required_depth) = (shared.slabs, shared.required_depth);
    *at_gaps = Some(shared);
    // This try's grasp goes no deeper than it was asked to (a deeper try came first).
    let grasp_depth = free_depth.min(depth);
    let grasp_depth = match support {
        Some(sp) => {
            let d = support_limited_depth(sp, &frame, (inner, top), grasp_depth, hand, config);
            if d < grasp_depth {
                // Down to the support is as deep as any finger can go: enough.
                required_depth = required_depth.min(d);
            }
            d
        }
        None => grasp_depth,
    };
    let mut h = GapHypothesis {
        segment,
        frame,
        width: span,
        segment_width: width,
        segment_middle: -(plus - minus) / 2.0,
        top,
        grasp_depth,
        required_depth,
        palm_points: 0,
        unseen: [0.0; 2],
        fits_opening,
        blocked_points,
        pass_gap: false,
    };
    // Without `explain`, what is known so far must pass before each costly test.
    let stops = |h: &GapHypothesis| {
        !explain
            && h.reason(config.gap_noise_points, config.max_unseen_fraction)
                .is_some()
    };
    if stops(&h) {
        return None;
    }
    // The fingers at the grasp must not go where the camera cannot see: the
    // share is of their reach below the top, where the object could hide
    // (above it the camera sees the free space, which would dilute it).
    let unseen = |sign: f64| {
        let below_top = finger_box(sign, (inner, top), grasp_depth, hand).below(top);
        unseen_fraction(cloud, &frame, &below_top, 0.005, config.unseen_margin)
    };
    h.unseen = [unseen(1.0), unseen(-1.0)];
    if stops(&h) {
        return None;
    }
    h.palm_points = palm_points(
        cloud,
        &frame,
        (top, grasp_depth),
        (-inner, inner),
        support,
        hand,
        config,
    );
    // The verdict is the absence of a reason: one rule, said once.
    h.pass_gap = h
        .reason(config.gap_noise_points, config.max_unseen_fraction)
        .is_none();
    (explain || h.pass_gap).then_some(h)
}

/// The hypothesis where a side has no free gap: said with a blocked count
/// above the noise allowance on that side.
fn no_free_gap(
    segment: u32,
    frame: HandleFrame,
    width: f64,
    top: f64,
    starts: [Option<f64>; 2],
    config: &DetectorConfig,
) -> GapHypothesis {
    GapHypothesis {
        segment,
        frame,
        width,
        segment_width: width,
        segment_middle: 0.0,
        top,
        grasp_depth: 0.0,
        required_depth: config.min_grasp_depth,
        palm_points: 0,
        unseen: [0.0; 2],
        fits_opening: false,
        blocked_points: starts.map(|s| if s.is_none() { usize::MAX } else { 0 }),
        pass_gap: false,
    }
}

/// The box a finger fills on one side (+1 or -1) of a handle whose free gaps
/// start at `inner`, its tip `depth` below the top.
fn finger_box(sign: f64, (inner, top): (f64, f64), depth: f64, hand: &GripperModel) -> LocalBox {
    let (t, l, half_w) = (
        hand.finger_thickness,
        hand.finger_length,
        hand.finger_width / 2.0,
    );
    let alpha = if sign > 0.0 {
        (inner, inner + t)
    } else {
        (-inner - t, -inner)
    };
    LocalBox::new(alpha, (-half_w, half_w), (top - depth, top + l))
}

/// How deep both fingers get before meeting the object's points (at most l;
/// the highest points beyond the noise allowance decide), and the points in
/// each finger's slab above the top (+a, -a).
fn finger_slabs(
    cloud: &Cloud,
    frame: &HandleFrame,
    (inner, top): (f64, f64),
    support: Option<&Support>,
    hand: &GripperModel,
    config: &DetectorConfig,
) -> (f64, [usize; 2]) {
    let l = hand.finger_length;
    let mut depth = l;
    let mut blocked = [0usize; 2];
    for (side, sign) in [1.0, -1.0].into_iter().enumerate() {
        let slab = finger_box(sign, (inner, top), l, hand);
        let mut heights: Vec<f64> = object_points(cloud, frame, &slab, support, config)
            .iter()
            .map(|q| q.z)
            .collect();
        heights.sort_by(|a, b| b.total_cmp(a));
        blocked[side] = heights.iter().filter(|&&z| z > top).count();
        let below: Vec<f64> = heights.into_iter().filter(|&z| z <= top).collect();
        if let Some(&z) = below.get(config.gap_noise_points) {
            depth = depth.min(top - z);
        }
    }
    (depth, blocked)
}

/// The support is solid: the deepest the fingers go (at most `depth`, in
/// 1 mm steps) with both staying `support_clearance` above it.
fn support_limited_depth(
    sp: &Support,
    frame: &HandleFrame,
    (inner, top): (f64, f64),
    depth: f64,
    hand: &GripperModel,
    config: &DetectorConfig,
) -> f64 {
    let clear = |d: f64| {
        [1.0, -1.0].iter().all(|&sign| {
            sp.box_floor(frame, &finger_box(sign, (inner, top), d, hand))
                >= config.support_clearance
        })
    };
    let mut d = depth;
    while d > 0.0 && !clear(d) {
        d -= 0.001;
    }
    d.max(0.0)
}

/// The palm at the grasp, fingertips `depth` below `top`: from its face, l
/// above the fingertips (the trial stops a little short, never deeper), up
/// `height` along n.
pub fn palm_box(top: f64, depth: f64, height: f64, hand: &GripperModel) -> LocalBox {
    let face = top - depth + hand.finger_length;
    LocalBox::new(
        (-hand.palm_width / 2.0, hand.palm_width / 2.0),
        (-hand.palm_depth / 2.0, hand.palm_depth / 2.0),
        (face, face + height),
    )
}

/// Whether a point in the palm's volume is in its way: every point is but
/// the handle's own top and its sensor noise: between the fingers
/// (`between` along a), within the fingers' width along f (`half_w`), and
/// within a gap margin above `top`. The palm reaches further along f than
/// the fingers: beside their strip a surface (a neighbour, or the object
/// rising along f) counts from the palm's face up, however close it is in height.
pub fn palm_obstacle(
    q: &Vector3<f64>,
    top: f64,
    between: (f64, f64),
    half_w: f64,
    config: &DetectorConfig,
) -> bool {
    !(q.x > between.0 && q.x < between.1 && q.y.abs() <= half_w && q.z < top + config.gap_margin)
}

/// Points in the way of the palm at the grasp (fingertips `depth` below
/// `top`), or usize::MAX when the palm would enter the support.
fn palm_points(
    cloud: &Cloud,
    frame: &HandleFrame,
    (top, depth): (f64, f64),
    between: (f64, f64),
    support: Option<&Support>,
    hand: &GripperModel,
    config: &DetectorConfig,
) -> usize {
    let palm = palm_box(top, depth, hand.palm_height, hand);
    if support.is_some_and(|sp| sp.box_floor(frame, &palm) < config.support_clearance) {
        usize::MAX
    } else {
        count_in_box(cloud, frame, &palm, |q| {
            palm_obstacle(q, top, between, hand.finger_width / 2.0, config)
        })
    }
}

/// A side that widens by more than this (m) between the top and where it
/// goes out of view is taken to widen further unseen: a curved side, not a
/// straight one whose top edge the segment stops short of.
const UNSEEN_WIDENING: f64 = 0.005;

/// How deep the fingers must reach below the top: past the object's widest
/// part between them, where its visible points are furthest out along a
/// (the axis of a lying cylinder, the top edge of a box), plus
/// `widest_margin`; at least `min_grasp_depth`. Support points are not the object.
fn required_depth(
    cloud: &Cloud,
    frame: &HandleFrame,
    inner: f64,
    top: f64,
    support: Option<&Support>,
    hand: &GripperModel,
    config: &DetectorConfig,
) -> f64 {
    let half_w = hand.finger_width / 2.0;
    let column = LocalBox::new(
        (-inner, inner),
        (-half_w, half_w),
        (top - hand.finger_length, top),
    );
    let bin = 0.002;
    let bins = (hand.finger_length / bin).ceil() as usize + 1;
    // Per side (+a, -a), how far out the object reaches at each depth.
    let mut reach = [vec![f64::NAN; bins], vec![f64::NAN; bins]];
    for q in object_points(cloud, frame, &column, support, config) {
        let k = (((top - q.z) / bin) as usize).min(bins - 1);
        let r = &mut reach[usize::from(q.x < 0.0)][k];
        *r = if r.is_nan() {
            q.x.abs()
        } else {
            r.max(q.x.abs())
        };
    }
    let mut required = config.min_grasp_depth;
    for profile in &reach {
        let seen: Vec<usize> = (0..bins).filter(|&k| !profile[k].is_nan()).collect();
        let (Some(&first), Some(&last)) = (seen.first(), seen.last()) else {
            continue;
        };
        let widest = seen.iter().map(|&k| profile[k]).fold(f64::MIN, f64::max);
        // The shallowest depth within 2 mm of the widest: a straight side is
        // widest at its top already.
        let k = seen
            .iter()
            .copied()
            .find(|&k| profile[k] >= widest - 0.002)
            .unwrap_or(first);
        // Still widening where the side goes out of view (a cylinder seen
        // obliquely): the widest part is unseen, so the fingers must reach
        // the support (infinitely deep until the support limits them), or
        // with no support known, go their full length.
        let unseen = last <= k + 2 && profile[k] - profile[first] > UNSEEN_WIDENING;
        let need = if unseen {
            if support.is_some() {
                f64::INFINITY
            } else {
                hand.finger_length
            }
        } else {
            (k as f64 + 1.0) * bin + config.widest_margin
        };
        required = required.max(need);
    }
    required
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detector::{cloud::build_cloud, segments::grow_segments, support::find_support};
    use std::path::Path;

    /// On a real frame (UCN 000000) every hypothesis the detector examines,
    /// both closing axes at every centre of every segment: the tries that
    /// stop at their first failed criterion give what measuring every try
    /// in full gives, field for field.
    #[test]
    fn quick_tries_give_what_full_tries_give() {
        let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/real/ucn");
        let frame = crate::sensor::read::read_frame(
            &d.join("000000-color.png"),
            &d.join("000000-depth.png"),
            &d.join("camera_params.json"),
            None,
        )
        .unwrap();
        let config = DetectorConfig::default();
        let hand = GripperModel::franka_hand();
        let cloud = build_cloud(&frame, &config);
        let segments = grow_segments(&cloud, &config).segments;
        let support = find_support(&cloud, &config);
        let (mut examined, mut passed) = (0, 0);
        for seg in &segments {
            for (closing, extent) in [(seg.minor, seg.major_extent), (seg.major, seg.minor_extent)]
            {
                let Some(view) = AxisView::new(&cloud, seg, closing) else {
                    continue;
                };
                for s in centre_offsets(extent, hand.finger_width, config.centres_per_axis) {
                    let (count, (lo, hi), top) = view.strip(s, hand.finger_width / 2.0);
                    if count < 3 {
                        continue;
                    }
                    let frame = HandleFrame {
                        center: seg.centroid + view.finger * s + view.closing * ((lo + hi) / 2.0),
                        closing: view.closing,
                        finger: view.finger,
                        normal: seg.normal,
                    };
                    let tries = |every| {
                        let view = (frame, hi - lo, top);
                        examine_gap_tries(
                            &cloud,
                            seg.id,
                            view,
                            support.as_ref(),
                            &hand,
                            &config,
                            every,
                        )
                    };
                    let quick = tries(false);
                    assert_eq!(quick, tries(true), "segment {} at {s}", seg.id);
                    examined += 1;
                    passed += usize::from(quick.pass_gap);
                }
            }
        }
        assert!(
            examined > 100 && passed > 5,
            "{examined} examined, {passed} passed"
        );
    }
}
