//! The analytic label of a grasp (README, "Labels and evaluation"; the paper's "true
//! handle"), from the true shapes of the settled scene: (1) the open hand at
//! the grasp pose intersects nothing; (2) closing along a, both fingers meet
//! the same object; (3) the contacts are antipodal: each contact normal lies
//! within atan(mu) of the line of the squeeze (the closing axis, along which
//! parallel jaws push). A false label records the first test that failed.

use crate::geometry::collision::{Compound, Obstacle};
use crate::scene::Scene;
use crate::sim::trial::Grasp;
use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};

/// Why a grasp is no true handle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LabelFailure {
    /// The open hand at the grasp pose intersects an object or the table.
    Collision,
    /// A finger closes without meeting any object.
    NoContact,
    /// The fingers meet different objects (or one meets the table).
    DifferentObjects,
    /// A contact normal is more than atan(mu) off the line between the contacts.
    NotAntipodal,
}

impl LabelFailure {
    /// The name as `candidates.csv` writes it.
    pub fn as_str(self) -> &'static str {
        match self {
            LabelFailure::Collision => "collision",
            LabelFailure::NoContact => "no_contact",
            LabelFailure::DifferentObjects => "different_objects",
            LabelFailure::NotAntipodal => "not_antipodal",
        }
    }
}

/// The label of one grasp.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Label {
    pub label: bool,
    pub failure: Option<LabelFailure>,
    /// The object both fingers meet, by body name.
    pub object: Option<String>,
    /// Opening at contact (m).
    pub width: Option<f64>,
}

/// Labels `grasp` in `scene` with friction coefficient `mu`.
pub fn label(scene: &Scene, grasp: &Grasp, mu: f64) -> Label {
    let hand = &scene.gripper;
    let fail = |failure| Label {
        label: false,
        failure: Some(failure),
        object: None,
        width: None,
    };
    let Some(pose) = grasp.hand_pose(hand.finger_length) else {
        return fail(LabelFailure::Collision);
    };
    let shapes: Vec<(String, Compound, Isometry3<f64>)> = scene
        .objects
        .iter()
        .map(|o| {
            (
                o.body.clone(),
                o.def.shape(),
                crate::geometry::pose_wxyz(o.pos, o.quat),
            )
        })
        .collect();
    let obstacles: Vec<(Option<&str>, Obstacle)> = shapes
        .iter()
        .map(|(name, c, p)| (Some(name.as_str()), Obstacle::Shape(c, *p)))
        .chain(std::iter::once((None, Obstacle::Table)))
        .collect();
    let (t, w, l, d) = (
        hand.finger_thickness,
        hand.finger_width,
        hand.finger_length,
        grasp.opening.clamp(0.0, hand.max_opening),
    );
    let finger_half = Vector3::new(t / 2.0, w / 2.0, l / 2.0);
    let finger_at =
        |sign: f64, q: f64| pose * Isometry3::translation(sign * (q + t / 2.0), 0.0, l / 2.0);
    let palm_half = Vector3::new(
        hand.palm_width / 2.0,
        hand.palm_depth / 2.0,
        hand.palm_height / 2.0,
    );
    let palm = pose * Isometry3::translation(0.0, 0.0, -hand.palm_height / 2.0);
    // (1) The open hand at the grasp pose.
    let open = d / 2.0;
    for (_, ob) in &obstacles {
        if ob.overlaps_box(palm_half, &palm)
            || [1.0, -1.0]
                .iter()
                .any(|&s| ob.overlaps_box(finger_half, &finger_at(s, open)))
        {
            return fail(LabelFailure::Collision);
        }
    }
    // (2) Each finger sweeps inwards to the centre: the first thing it meets.
    let closing = pose.rotation * Vector3::x();
    let mut contacts = Vec::new();
    for sign in [1.0, -1.0] {
        let start = finger_at(sign, open);
        let travel = -closing * sign * open;
        let first = obstacles
            .iter()
            .filter_map(|(name, ob)| {
                ob.cast_box(finger_half, &start, travel)
                    .map(|hit| (*name, hit))
            })
            .min_by(|a, b| a.1.0.total_cmp(&b.1.0));
        let Some((name, (toi, point, normal))) = first else {
            return fail(LabelFailure::NoContact);
        };
        contacts.push((name, open * (1.0 - toi), point, normal));
    }
    let (plus, minus) = (&contacts[0], &contacts[1]);
    let (Some(a), Some(b)) = (plus.0, minus.0) else {
        return fail(LabelFailure::DifferentObjects);
    };
    if a != b {
        return fail(LabelFailure::DifferentObjects);
    }
    let width = plus.1 + minus.1;
    // (3) Antipodal: each outward normal within the friction cone about the line
    // of the squeeze. Parallel jaws squeeze along the closing axis; where a pad
    // lies flat on a face the "line between the contacts" is any pair of points
    // of the two patches, so the closing axis is the well-defined line.
    let cone = mu.atan();
    let axis = closing;
    let within = |n: Vector3<f64>, dir: Vector3<f64>| n.dot(&dir).clamp(-1.0, 1.0).acos() <= cone;
    if !(within(plus.3, axis) && within(minus.3, -axis)) {
        return Label {
            label: false,
            failure: Some(LabelFailure::NotAntipodal),
            object: Some(a.to_string()),
            width: Some(width),
        };
    }
    Label {
        label: true,
        failure: None,
        object: Some(a.to_string()),
        width: Some(width),
    }
}
