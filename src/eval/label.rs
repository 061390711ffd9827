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
    /// With a collision: what the open hand meets first.
    pub collided: Option<Collided>,
}

/// The part of the open hand that collides, and what with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Collided {
    /// "palm" or "finger".
    pub part: String,
    /// The body it enters, by name (None: the table).
    pub body: Option<String>,
    /// How deep it enters (m, to 0.1 mm, at most `MAX_COLLISION_DEPTH`): the
    /// largest inward offset of the part's box faces that still overlaps.
    /// A graze of a millimetre or less is within a frame's resolution.
    pub depth: f64,
}

/// Collision depths are resolved up to this (m).
pub const MAX_COLLISION_DEPTH: f64 = 0.02;

/// Labels `grasp` in `scene` with friction coefficient `mu`.
pub fn label(scene: &Scene, grasp: &Grasp, mu: f64) -> Label {
    let fail = |failure| Label {
        label: false,
        failure: Some(failure),
        object: None,
        width: None,
        collided: None,
    };
    let Some(hand) = OpenHand::new(&scene.gripper, grasp) else {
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
    // (1) The open hand at the grasp pose.
    if let Some((part, body, obstacle)) = hand.collides(&obstacles) {
        return Label {
            collided: Some(Collided {
                part: part.to_string(),
                body: body.map(str::to_string),
                depth: hand.depth_into(part, obstacle),
            }),
            ..fail(LabelFailure::Collision)
        };
    }
    // (2) Both fingers, closing, meet the same object.
    let [plus, minus] = match hand.close(&obstacles) {
        Ok(contacts) => contacts,
        Err(failure) => return fail(failure),
    };
    let (Some(a), Some(b)) = (plus.object, minus.object) else {
        return fail(LabelFailure::DifferentObjects);
    };
    if a != b {
        return fail(LabelFailure::DifferentObjects);
    }
    let width = plus.travel + minus.travel;
    // (3) Antipodal: each outward normal within the friction cone about the line
    // of the squeeze. Parallel jaws squeeze along the closing axis; where a pad
    // lies flat on a face the "line between the contacts" is any pair of points
    // of the two patches, so the closing axis is the well-defined line.
    let cone = mu.atan();
    let axis = hand.closing();
    let within = |n: Vector3<f64>, dir: Vector3<f64>| n.dot(&dir).clamp(-1.0, 1.0).acos() <= cone;
    let antipodal = within(plus.normal, axis) && within(minus.normal, -axis);
    Label {
        label: antipodal,
        failure: (!antipodal).then_some(LabelFailure::NotAntipodal),
        object: Some(a.to_string()),
        width: Some(width),
        collided: None,
    }
}

/// Where a closing finger first meets something.
struct Contact<'a> {
    /// The body it meets (None: the table).
    object: Option<&'a str>,
    /// How far the finger travelled inwards to get there (m).
    travel: f64,
    /// The surface normal there.
    normal: Vector3<f64>,
}

/// The hand at the grasp pose, open to the grasp's opening: two finger
/// boxes and the palm, in the world.
struct OpenHand {
    pose: Isometry3<f64>,
    finger_half: Vector3<f64>,
    palm_half: Vector3<f64>,
    palm: Isometry3<f64>,
    /// Half the opening: where each finger's inner face starts (m).
    open: f64,
    thickness: f64,
    length: f64,
}

impl OpenHand {
    fn new(hand: &crate::gripper::GripperModel, grasp: &Grasp) -> Option<OpenHand> {
        let pose = grasp.hand_pose(hand.finger_length)?;
        let (t, w, l) = (hand.finger_thickness, hand.finger_width, hand.finger_length);
        Some(OpenHand {
            pose,
            finger_half: Vector3::new(t / 2.0, w / 2.0, l / 2.0),
            palm_half: Vector3::new(
                hand.palm_width / 2.0,
                hand.palm_depth / 2.0,
                hand.palm_height / 2.0,
            ),
            palm: pose * Isometry3::translation(0.0, 0.0, -hand.palm_height / 2.0),
            open: grasp.opening.clamp(0.0, hand.max_opening) / 2.0,
            thickness: t,
            length: l,
        })
    }

    fn closing(&self) -> Vector3<f64> {
        self.pose.rotation * Vector3::x()
    }

    /// The finger on side `sign` with its inner face `q` from the centre.
    fn finger_at(&self, sign: f64, q: f64) -> Isometry3<f64> {
        self.pose
            * Isometry3::translation(sign * (q + self.thickness / 2.0), 0.0, self.length / 2.0)
    }

    /// The first part of the open hand that overlaps an obstacle, the
    /// obstacle's body name (None: the table), and the obstacle.
    fn collides<'a, 'o>(
        &self,
        obstacles: &'o [(Option<&'a str>, Obstacle<'o>)],
    ) -> Option<(&'static str, Option<&'a str>, &'o Obstacle<'o>)> {
        obstacles.iter().find_map(|(name, ob)| {
            ["palm", "finger"]
                .into_iter()
                .find(|part| self.part_overlaps(part, ob, 0.0))
                .map(|part| (part, *name, ob))
        })
    }

    /// Whether `part` ("palm", or either "finger"), its box's faces moved
    /// `inset` inwards, overlaps `obstacle`.
    fn part_overlaps(&self, part: &str, obstacle: &Obstacle, inset: f64) -> bool {
        let shrink = |half: Vector3<f64>| half.map(|h| (h - inset).max(0.0));
        if part == "palm" {
            obstacle.overlaps_box(shrink(self.palm_half), &self.palm)
        } else {
            [1.0, -1.0].iter().any(|&s| {
                obstacle.overlaps_box(shrink(self.finger_half), &self.finger_at(s, self.open))
            })
        }
    }

    /// How deep `part` enters `obstacle`: bisected on the inward offset of
    /// its box's faces.
    fn depth_into(&self, part: &str, obstacle: &Obstacle) -> f64 {
        let overlaps = |inset: f64| self.part_overlaps(part, obstacle, inset);
        let (mut lo, mut hi) = (0.0, MAX_COLLISION_DEPTH);
        if overlaps(hi) {
            return hi;
        }
        while hi - lo > 1e-4 {
            let mid = (lo + hi) / 2.0;
            if overlaps(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// Each finger sweeps inwards to the centre: the first thing it meets
    /// (+a side, then -a), or `NoContact`.
    fn close<'a>(
        &self,
        obstacles: &[(Option<&'a str>, Obstacle)],
    ) -> Result<[Contact<'a>; 2], LabelFailure> {
        let closing = self.closing();
        let contact = |sign: f64| -> Result<Contact<'a>, LabelFailure> {
            let start = self.finger_at(sign, self.open);
            let travel = -closing * sign * self.open;
            obstacles
                .iter()
                .filter_map(|(name, ob)| {
                    ob.cast_box(self.finger_half, &start, travel)
                        .map(|hit| (*name, hit))
                })
                .min_by(|a, b| a.1.0.total_cmp(&b.1.0))
                .map(|(object, (toi, _, normal))| Contact {
                    object,
                    travel: self.open * (1.0 - toi),
                    normal,
                })
                .ok_or(LabelFailure::NoContact)
        };
        Ok([contact(1.0)?, contact(-1.0)?])
    }
}
