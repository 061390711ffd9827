//! Stage 3, the occlusion filter (paper, "Finding two boundary lines", last
//! paragraph, criterion 2). From the boundary lines (where each finger touches)
//! it builds the volume the fingers and the palm sweep along the approach,
//! from the pre-grasp stand-off down to the grasp, beyond the local region of
//! the gap test, and rejects the handle when cloud points lie in that path.

use super::boundary::BoundaryLines;
use super::cloud::Cloud;
use super::config::DetectorConfig;
use super::gap::{GapHypothesis, palm_box, palm_obstacle};
use super::handle::{LocalBox, points_in_box};
use super::support::Support;
use crate::gripper::GripperModel;

/// Criterion 2's findings for one hypothesis.
#[derive(Clone, Debug, PartialEq)]
pub struct Occlusion {
    /// Where the fingers go down (m along a from c): outside the boundary
    /// line's contact and the gap test's free gap; the gap alone when a side has no line.
    pub contacts: [f64; 2],
    /// Points inside the swept fingers and palm.
    pub points_in_path: usize,
    /// The swept volume would enter the support.
    pub enters_support: bool,
    /// Criterion 2's verdict (true when the stage is switched off).
    pub pass_occlusion: bool,
}

/// The boxes the gripper sweeps: two fingers and the palm, in handle coordinates.
pub fn swept_boxes(
    h: &GapHypothesis,
    contacts: [f64; 2],
    hand: &GripperModel,
    config: &DetectorConfig,
) -> [LocalBox; 3] {
    let t = hand.finger_thickness;
    let half_w = hand.finger_width / 2.0;
    let margin = config.gap_margin;
    let bottom = h.top - h.grasp_depth + margin;
    let reach = h.top + config.approach_stroke;
    let (plus, minus) = (contacts[0].max(0.0) + margin, contacts[1].min(0.0) - margin);
    [
        LocalBox::new((plus, plus + t), (-half_w, half_w), (bottom, reach)),
        LocalBox::new((minus - t, minus), (-half_w, half_w), (bottom, reach)),
        palm_box(
            h.top,
            h.grasp_depth,
            hand.palm_height + config.approach_stroke,
            hand,
        ),
    ]
}

pub fn occlusion_filter(
    cloud: &Cloud,
    h: &GapHypothesis,
    lines: &BoundaryLines,
    support: Option<&Support>,
    hand: &GripperModel,
    config: &DetectorConfig,
) -> Occlusion {
    // A finger goes down outside both its boundary line and the free gap the
    // gap test found (the object's own sides lie between the two).
    let line = |side: usize| lines.sides[side].line.and(lines.sides[side].contact);
    let contacts = [
        line(0).map_or(h.width / 2.0, |c| c.max(h.width / 2.0)),
        line(1).map_or(-h.width / 2.0, |c| c.min(-h.width / 2.0)),
    ];
    let boxes = swept_boxes(h, contacts, hand, config);
    let [plus, minus, palm] = &boxes;
    // Between the fingers' inner faces.
    let between = (minus.hi.x, plus.lo.x);
    let points_in_path = [plus, minus]
        .iter()
        .map(|b| points_in_box(cloud, &h.frame, b).len())
        .sum::<usize>()
        + points_in_box(cloud, &h.frame, palm)
            .iter()
            .filter(|q| palm_obstacle(q, h.top, between, config))
            .count();
    // Stage 1 kept the fingers `support_clearance` off the support at the
    // grasp; the swept boxes lie a gap margin outside them (so lower on a
    // tilted approach) and fail only where they would really enter it.
    let enters_support =
        support.is_some_and(|sp| boxes.iter().any(|b| sp.box_floor(&h.frame, b) < 0.0));
    let pass_occlusion = (points_in_path <= config.occlusion_noise_points && !enters_support)
        || !config.stages.occlusion;
    Occlusion {
        contacts,
        points_in_path,
        enters_support,
        pass_occlusion,
    }
}
