//! Stage 3, the occlusion filter (paper, "Finding two boundary lines", last
//! paragraph, criterion 2). From the boundary lines (where each finger touches)
//! it builds the volume the fingers and the palm sweep along the approach,
//! from the pre-grasp stand-off down to the grasp, beyond the local region of
//! the gap test, and rejects the handle when cloud points lie in that path,
//! when it enters the support, or when too much of it is hidden behind
//! observed surfaces (unseen space is not free space).

use super::boundary::BoundaryLines;
use super::cloud::Cloud;
use super::config::DetectorConfig;
use super::gap::{GapHypothesis, palm_box, palm_obstacle};
use super::handle::{LocalBox, count_in_box, unseen_fraction};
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
    /// Share of each swept box (+a finger, -a finger, palm) hidden behind
    /// observed surfaces; the fingers' below the handle's top (above it the
    /// camera sees the free space, which would dilute it), as in stage 1.
    pub unseen: [f64; 3],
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
        .map(|b| count_in_box(cloud, &h.frame, b, |_| true))
        .sum::<usize>()
        + count_in_box(cloud, &h.frame, palm, |q| {
            palm_obstacle(q, h.top, between, hand.finger_width / 2.0, config)
        });
    // Stage 1 kept the fingers `support_clearance` off the support at the
    // grasp; the swept boxes lie a gap margin outside them (so lower on a
    // tilted approach) and fail only where they would really enter it.
    let enters_support =
        support.is_some_and(|sp| boxes.iter().any(|b| sp.box_floor(&h.frame, b) < 0.0));
    let unseen_share =
        |b: &LocalBox| unseen_fraction(cloud, &h.frame, b, 0.005, config.unseen_margin);
    let unseen = [
        unseen_share(&plus.below(h.top)),
        unseen_share(&minus.below(h.top)),
        unseen_share(palm),
    ];
    let hidden = unseen.iter().any(|&u| u > config.max_unseen_fraction);
    let pass_occlusion =
        (points_in_path <= config.occlusion_noise_points && !enters_support && !hidden)
            || !config.stages.occlusion;
    Occlusion {
        contacts,
        points_in_path,
        enters_support,
        unseen,
        pass_occlusion,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detector::boundary::Side;
    use crate::detector::handle::HandleFrame;
    use crate::sensor::Intrinsics;
    use nalgebra::Vector3;

    /// An organized cloud whose depth at each pixel is `depth(u, v)`.
    fn cloud(depth: impl Fn(usize, usize) -> f64) -> Cloud {
        Cloud::of_depths(Intrinsics::from_fovy(45.0, 640, 480), depth)
    }

    /// Depth at column `u`: a 30 mm wide bar 0.6 m from the camera, facing
    /// it, the background 0.4 m behind; or, with `screen`, a plate at 0.3 m.
    fn bar(u: usize, screen: bool) -> f64 {
        let k = Intrinsics::from_fovy(45.0, 640, 480);
        let x = (u as f64 - k.cx) / k.fx * 0.6;
        if screen {
            0.3
        } else if x.abs() < 0.015 {
            0.6
        } else {
            1.0
        }
    }

    /// A handle across the bar, 20 mm deep.
    fn handle() -> GapHypothesis {
        GapHypothesis {
            segment: 0,
            frame: HandleFrame {
                center: Vector3::new(0.0, 0.0, 0.6),
                closing: Vector3::x(),
                finger: Vector3::new(0.0, -1.0, 0.0),
                normal: -Vector3::z(),
            },
            width: 0.03,
            segment_width: 0.03,
            segment_middle: 0.0,
            top: 0.0,
            grasp_depth: 0.02,
            required_depth: 0.01,
            palm_points: 0,
            unseen: [0.0; 2],
            fits_opening: true,
            blocked_points: [0; 2],
            pass_gap: true,
        }
    }

    fn no_lines() -> BoundaryLines {
        let side = || Side {
            boundary_points: 0,
            kept: Vec::new(),
            contact: None,
            line: None,
        };
        BoundaryLines {
            sides: [side(), side()],
            angle_deg: None,
            axis_deg: None,
            pass_parallel: true,
            reason: None,
        }
    }

    /// A plate 0.3 m from the camera over the upper half of the image lies
    /// in front of the whole approach path (none of its points in it), so
    /// the path is half unseen: stage 3 fails it for what it cannot see.
    #[test]
    fn an_approach_path_hidden_behind_a_nearer_surface_fails_stage_3() {
        let hand = GripperModel::franka_hand();
        let config = DetectorConfig::default();
        let k = Intrinsics::from_fovy(45.0, 640, 480);
        let open = cloud(|u, _| bar(u, false));
        let o = occlusion_filter(&open, &handle(), &no_lines(), None, &hand, &config);
        assert!(o.pass_occlusion, "a clear path fails: {o:?}");
        assert!(o.unseen.iter().all(|&u| u == 0.0), "{o:?}");
        let covered = cloud(|u, v| bar(u, (v as f64) < k.cy));
        let o = occlusion_filter(&covered, &handle(), &no_lines(), None, &hand, &config);
        assert_eq!(o.points_in_path, 0, "the plate is not in the path");
        assert!(o.unseen[2] > 0.4, "the palm's path half hidden: {o:?}");
        assert!(!o.pass_occlusion, "{o:?}");
    }
}
