//! Stage 3 of the baseline: handles, antipodal grasps that others line up
//! with (GPD's clustering: axes within 12 deg, positions within 5 cm,
//! offsets across the axis within 5 mm), and the candidates it emits.

use super::PasPlattConfig;
use super::hand_search::{Antipodal, Grasp};
use crate::detector::Candidate;
use crate::detector::cloud::Cloud;
use crate::gripper::GripperModel;
use nalgebra::Matrix3;

const AXIS_ALIGN_DEG: f64 = 12.0;
const MAX_DISTANCE: f64 = 0.05;
const AXIS_ALIGN_DISTANCE: f64 = 0.005;

/// How many other full antipodal grasps line up with grasp `i`.
fn inliers(grasps: &[Grasp], i: usize) -> usize {
    let g = &grasps[i];
    let across = Matrix3::identity() - g.axis * g.axis.transpose();
    let cos = AXIS_ALIGN_DEG.to_radians().cos();
    grasps
        .iter()
        .enumerate()
        .filter(|&(j, o)| {
            let delta = g.centre - o.centre;
            j != i
                && o.antipodal == Antipodal::Full
                && g.axis.dot(&o.axis).abs() > cos
                && delta.norm() <= MAX_DISTANCE
                && (across * delta).norm() <= AXIS_ALIGN_DISTANCE
        })
        .count()
}

/// The candidates of a frame: the handles ranked by their inliers (more
/// first, then by id), then every other hypothesis by id.
pub fn rank(
    cloud: &Cloud,
    grasps: Vec<Grasp>,
    hand: &GripperModel,
    config: &PasPlattConfig,
) -> Vec<Candidate> {
    let counts: Vec<Option<usize>> = (0..grasps.len())
        .map(|i| (grasps[i].antipodal == Antipodal::Full).then(|| inliers(&grasps, i)))
        .collect();
    let mut handles: Vec<usize> = (0..grasps.len())
        .filter(|&i| counts[i].is_some_and(|c| c >= config.min_inliers))
        .collect();
    handles.sort_by_key(|&i| (std::cmp::Reverse(counts[i]), i));
    let mut rank = vec![None; grasps.len()];
    for (r, &i) in handles.iter().enumerate() {
        rank[i] = Some(r + 1);
    }
    let mut candidates: Vec<Candidate> = grasps
        .iter()
        .enumerate()
        .map(|(i, g)| candidate(cloud, i, g, counts[i], rank[i], hand, config))
        .collect();
    candidates.sort_by_key(|c| (c.rank.is_none(), c.rank, c.id));
    candidates
}

fn candidate(
    cloud: &Cloud,
    id: usize,
    g: &Grasp,
    inliers: Option<usize>,
    rank: Option<usize>,
    hand: &GripperModel,
    config: &PasPlattConfig,
) -> Candidate {
    let antipodal = g.antipodal == Antipodal::Full;
    let handle = rank.is_some();
    let rejected = match (g.antipodal, inliers) {
        (Antipodal::No, _) => Some("antipodal: no contact normal within the friction cone".into()),
        (Antipodal::Half, _) => Some("antipodal: half (one side only)".into()),
        (Antipodal::Full, Some(n)) if !handle => Some(format!(
            "handle: {n} aligned antipodal grasps, fewer than {}",
            config.min_inliers
        )),
        _ => None,
    };
    let opening = hand.max_opening;
    Candidate {
        id,
        segment: g.sample as u32,
        rank,
        stage: 1 + u8::from(antipodal) + u8::from(handle),
        pass_gap: true,
        pass_parallel: antipodal,
        pass_occlusion: handle,
        rejected,
        duplicate_of: None,
        gap_finding: None,
        required_depth: None,
        cost: None,
        features: None,
        center: g.centre.into(),
        approach: g.approach.into(),
        closing: g.closing.into(),
        finger: (-g.approach).cross(&g.closing).into(),
        pixel: cloud.intrinsics.pixel(&g.centre),
        width: g.width,
        radius: g.width / 2.0,
        opening,
        grasp_depth: g.grasp_depth,
        top: 0.0,
        tip: None,
        centre_offset: 0.0,
        lines: None,
        boundary_points: [0, 0],
        kept_points: [0, 0],
        contacts: [opening / 2.0, -opening / 2.0],
        points_in_path: 0,
    }
}
