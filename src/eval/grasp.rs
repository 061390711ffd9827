//! From a detected handle (camera frame) to the grasp the hand executes (world frame).

use crate::detector::Candidate;
use crate::gripper::GripperModel;
use crate::sim::trial::Grasp;
use nalgebra::{Isometry3, Point3, Vector3};

/// How far short of the free depth the gap test found the fingertips stop (m):
/// they must not graze what limited that depth, nor the palm a top the
/// fingers reach their full length below. Measured from the handle's top
/// (the highest point of the finger strip, as the gap test measures), about
/// a sensor noise sigma and two pixels' footprint.
pub const TIP_CLEARANCE: f64 = 0.002;

/// The world-frame grasp of a handle: the fingertips go down the approach
/// from the handle's top by the depth the gap test found free (at most l),
/// less a clearance, with the hand opened as far as the handle says (not the
/// full d). A handle that names its tip (an external detector's grasp)
/// goes there.
pub fn grasp_from_handle(
    handle: &Candidate,
    world_from_camera: &Isometry3<f64>,
    hand: &GripperModel,
) -> Grasp {
    let approach = world_from_camera.rotation * Vector3::from(handle.approach);
    let closing = world_from_camera.rotation * Vector3::from(handle.closing);
    let center = world_from_camera * Point3::from(Vector3::from(handle.center));
    let tip = match handle.tip {
        Some(tip) => (world_from_camera * Point3::from(tip)).coords,
        None => {
            let depth = handle.grasp_depth.min(hand.finger_length) - TIP_CLEARANCE - handle.top;
            center.coords + approach * depth
        }
    };
    Grasp {
        tip: tip.into(),
        approach: approach.into(),
        closing: closing.into(),
        opening: handle.opening.min(hand.max_opening),
    }
}
