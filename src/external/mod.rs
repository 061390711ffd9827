//! Bring your own detector: any program that reads a frame and answers
//! grasps is evaluated on the same scenes, labels and physics as the
//! built-in detectors.
//!
//! The protocol (version [`PROTOCOL_VERSION`], README "External detectors"):
//! edgegrasp starts the user's command once per worker and writes one JSON
//! request a line to its stdin, one per frame; the detector answers one
//! JSON line on stdout. A request names the frame's files (colour PNG, depth
//! as uint16 millimetres PNG and float32 metres `.npy`, `camera.json`) and
//! the hand (l, t, w, d). A reply lists grasps in the camera frame (OpenCV
//! axes, metres): the point midway between the fingertips where they close,
//! the approach, the closing axis and the opening width; optionally a score
//! (higher is better: it decides the rank) and the stage (1-3) the grasp
//! reached in the detector's own pipeline (default 3: a final grasp).
//! Unknown keys are ignored both ways, so the protocol can grow.
//!
//! This file is the protocol's pure half: messages, validation, and the
//! candidates the harness evaluates. [`process`] runs the program;
//! [`offline`] reads grasps computed elsewhere.

pub mod offline;
pub mod process;

use crate::detector::Candidate;
use crate::gripper::GripperModel;
use crate::sensor::Intrinsics;
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// An external detector as a run holds it: what it is (serialised: the
/// run's detector configuration hash is of this) and where its grasps come from.
#[derive(Clone, Debug, Serialize)]
pub struct External {
    /// The name its rows carry (`--detector-name`).
    pub name: String,
    /// The command line, when it runs through the protocol.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub command: Option<String>,
    /// How long a reply may take (s), with `command`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timeout_s: Option<f64>,
    /// sha256 of the grasps file, when the grasps come from one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grasps_sha256: Option<String>,
    #[serde(skip)]
    source: Source,
}

#[derive(Clone, Debug)]
enum Source {
    Process(Arc<process::Pool>),
    File(Arc<offline::GraspFile>),
}

impl PartialEq for External {
    fn eq(&self, other: &Self) -> bool {
        (
            &self.name,
            &self.command,
            self.timeout_s,
            &self.grasps_sha256,
        ) == (
            &other.name,
            &other.command,
            other.timeout_s,
            &other.grasps_sha256,
        )
    }
}

impl External {
    /// A detector run as `command` through the protocol.
    pub fn command(name: &str, command: &str, timeout_s: f64) -> External {
        External {
            name: name.to_string(),
            command: Some(command.to_string()),
            timeout_s: Some(timeout_s),
            grasps_sha256: None,
            source: Source::Process(Arc::new(process::Pool::new(
                command,
                std::time::Duration::from_secs_f64(timeout_s),
            ))),
        }
    }

    /// Grasps computed offline, read from a file.
    pub fn file(name: &str, grasps: offline::GraspFile) -> External {
        External {
            name: name.to_string(),
            command: None,
            timeout_s: None,
            grasps_sha256: Some(grasps.sha256.clone()),
            source: Source::File(Arc::new(grasps)),
        }
    }

    /// The grasps for frame `number`, or why there are none.
    pub fn grasps(
        &self,
        number: u64,
        frame: &crate::sensor::Frame,
        hand: &GripperModel,
    ) -> std::result::Result<Vec<ExternalGrasp>, String> {
        match &self.source {
            Source::Process(pool) => pool.ask(number, frame, hand.into()),
            Source::File(file) => file.grasps(number),
        }
    }

    /// Why the run stopped asking the detector (it exited twice), if it did.
    pub fn stopped(&self) -> Option<String> {
        match &self.source {
            Source::Process(pool) => pool.stopped(),
            Source::File(_) => None,
        }
    }
}

/// The protocol version requests carry.
pub const PROTOCOL_VERSION: u32 = 1;

/// How far an axis may be from unit length, and two axes from orthogonal
/// (|a . b|), before a reply is refused: float32 round-off passes, a
/// non-normalised vector does not.
pub const AXIS_TOLERANCE: f64 = 1e-3;

/// The hand as a request names it (m).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandSize {
    /// l: finger length.
    pub l: f64,
    /// t: finger thickness along the closing axis.
    pub t: f64,
    /// w: finger width across it.
    pub w: f64,
    /// d: the largest opening.
    pub d: f64,
}

impl From<&GripperModel> for HandSize {
    fn from(hand: &GripperModel) -> Self {
        HandSize {
            l: hand.finger_length,
            t: hand.finger_thickness,
            w: hand.finger_width,
            d: hand.max_opening,
        }
    }
}

/// One request: a frame as files, and the hand.
#[derive(Clone, Debug, Serialize)]
pub struct Request<'a> {
    pub version: u32,
    pub frame: u64,
    pub color: &'a Path,
    pub depth_png: &'a Path,
    pub depth_npy: &'a Path,
    pub camera: &'a Path,
    pub gripper: HandSize,
}

/// One grasp of a reply (camera frame, OpenCV axes, metres).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExternalGrasp {
    /// Midway between the fingertips where they close.
    pub center: [f64; 3],
    /// The direction the hand moves in along its fingers (unit).
    pub approach: [f64; 3],
    /// a: the closing axis (unit, orthogonal to the approach).
    pub closing: [f64; 3],
    /// The opening before the fingers close (m); the hand opens at most d.
    pub width: f64,
    /// Higher is better; decides the rank (ties keep the reply's order).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score: Option<f64>,
    /// The last stage of the detector's own pipeline this grasp passed (1-3);
    /// only stage-3 grasps are ranked. (default: 3)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage: Option<u8>,
}

/// A reply as the detector wrote it; which of `grasps` and `error` it has is
/// checked by [`parse_reply`].
#[derive(Clone, Debug, Deserialize)]
struct Reply {
    frame: Option<u64>,
    grasps: Option<Vec<ExternalGrasp>>,
    error: Option<String>,
}

/// What a reply line says about a frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Answer {
    /// The reply is about this frame: its grasps, or why there are none.
    Frame(std::result::Result<Vec<ExternalGrasp>, String>),
    /// The reply names another frame (a late answer to an earlier request).
    Other(u64),
}

/// Reads one reply line for request `frame`. A line that is not a reply at
/// all (not JSON, no `frame`) is this frame's error.
pub fn parse_reply(line: &str, frame: u64) -> Answer {
    let reply: Reply = match serde_json::from_str(line) {
        Ok(r) => r,
        Err(e) => {
            return Answer::Frame(Err(format!(
                "reply is not valid JSON ({e}): {}",
                excerpt(line)
            )));
        }
    };
    match reply.frame {
        None => Answer::Frame(Err(format!("reply has no \"frame\": {}", excerpt(line)))),
        Some(f) if f != frame => Answer::Other(f),
        Some(_) => Answer::Frame(match (reply.grasps, reply.error) {
            (_, Some(e)) => Err(format!("the detector reports: {e}")),
            (Some(grasps), None) => grasps
                .iter()
                .enumerate()
                .try_for_each(|(i, g)| validate(g).map_err(|e| format!("grasp {i}: {e}")))
                .map(|()| grasps),
            (None, None) => Err("reply has neither \"grasps\" nor \"error\"".into()),
        }),
    }
}

/// The first 120 characters of a line, for an error message.
fn excerpt(line: &str) -> String {
    let line = line.trim();
    match line.char_indices().nth(120) {
        Some((i, _)) => format!("{}...", &line[..i]),
        None => line.to_string(),
    }
}

/// Whether a grasp is one the hand can take: finite, unit orthogonal axes,
/// a positive width, a stage within 1-3.
pub fn validate(g: &ExternalGrasp) -> std::result::Result<(), String> {
    let finite = g
        .center
        .iter()
        .chain(&g.approach)
        .chain(&g.closing)
        .chain(std::iter::once(&g.width))
        .chain(g.score.iter())
        .all(|v| v.is_finite());
    if !finite {
        return Err("a value is not finite".into());
    }
    let (approach, closing) = (Vector3::from(g.approach), Vector3::from(g.closing));
    for (name, v, given) in [
        ("approach", approach, g.approach),
        ("closing", closing, g.closing),
    ] {
        if (v.norm() - 1.0).abs() > AXIS_TOLERANCE {
            return Err(format!(
                "{name} {given:?} is not a unit vector (length {:.4})",
                v.norm()
            ));
        }
    }
    let dot = approach.dot(&closing);
    if dot.abs() > AXIS_TOLERANCE {
        return Err(format!(
            "approach and closing are not orthogonal (dot product {dot:.4})"
        ));
    }
    if g.width <= 0.0 {
        return Err(format!("width {} is not positive", g.width));
    }
    if let Some(s) = g.stage
        && !(1..=3).contains(&s)
    {
        return Err(format!("stage {s} is not within 1-3"));
    }
    Ok(())
}

/// The candidates the harness evaluates for a frame's grasps: one per grasp
/// in the reply's order (its id), the stage-3 ones ranked by score (higher
/// first; equal or missing scores keep the reply's order, missing last).
/// The fingertips go where the grasp says (`tip`); the hand opens to the
/// grasp's width, at most d.
pub fn candidates(
    grasps: &[ExternalGrasp],
    intrinsics: &Intrinsics,
    hand: &GripperModel,
) -> Vec<Candidate> {
    let mut ranked: Vec<usize> = (0..grasps.len())
        .filter(|&i| grasps[i].stage.unwrap_or(3) == 3)
        .collect();
    let score = |i: usize| grasps[i].score.unwrap_or(f64::NEG_INFINITY);
    ranked.sort_by(|&a, &b| score(b).total_cmp(&score(a)).then(a.cmp(&b)));
    let mut rank = vec![None; grasps.len()];
    for (r, &i) in ranked.iter().enumerate() {
        rank[i] = Some(r + 1);
    }
    grasps
        .iter()
        .zip(rank)
        .enumerate()
        .map(|(id, (g, rank))| candidate(id, g, rank, intrinsics, hand))
        .collect()
}

fn candidate(
    id: usize,
    g: &ExternalGrasp,
    rank: Option<usize>,
    intrinsics: &Intrinsics,
    hand: &GripperModel,
) -> Candidate {
    let stage = g.stage.unwrap_or(3);
    let (approach, closing) = (Vector3::from(g.approach), Vector3::from(g.closing));
    let opening = g.width.min(hand.max_opening);
    let center = Point3::from(g.center);
    Candidate {
        id,
        segment: 0,
        rank,
        stage,
        pass_gap: true,
        pass_parallel: stage >= 2,
        pass_occlusion: stage >= 3,
        rejected: (stage < 3).then(|| format!("external: stage {stage}")),
        duplicate_of: None,
        gap_finding: None,
        required_depth: None,
        cost: g.score.map(|s| -s),
        features: None,
        center: g.center,
        approach: g.approach,
        closing: g.closing,
        finger: (-approach).cross(&closing).into(),
        pixel: intrinsics
            .project(&center)
            .map_or([f64::NAN; 2], |(u, v)| [u, v]),
        width: g.width,
        radius: g.width / 2.0,
        opening,
        grasp_depth: 0.0,
        top: 0.0,
        tip: Some(g.center),
        centre_offset: 0.0,
        lines: None,
        boundary_points: [0, 0],
        kept_points: [0, 0],
        contacts: [opening / 2.0, -opening / 2.0],
        points_in_path: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grasp(score: Option<f64>, stage: Option<u8>) -> ExternalGrasp {
        ExternalGrasp {
            center: [0.0, 0.0, 0.5],
            approach: [0.0, 0.0, 1.0],
            closing: [1.0, 0.0, 0.0],
            width: 0.05,
            score,
            stage,
        }
    }

    #[test]
    fn replies_are_read_checked_and_matched_to_their_frame() {
        let ok = r#"{"frame": 4, "grasps": [{"center": [0, 0, 0.5], "approach": [0, 0, 1], "closing": [1, 0, 0], "width": 0.05, "colour": "ignored"}], "extra": 1}"#;
        assert_eq!(
            parse_reply(ok, 4),
            Answer::Frame(Ok(vec![grasp(None, None)]))
        );
        assert_eq!(parse_reply(ok, 5), Answer::Other(4));
        let bad = |line: &str| match parse_reply(line, 1) {
            Answer::Frame(Err(e)) => e,
            other => panic!("{line}: {other:?}"),
        };
        assert!(bad("hello").contains("not valid JSON"));
        assert!(bad(r#"{"grasps": []}"#).contains("no \"frame\""));
        assert!(bad(r#"{"frame": 1}"#).contains("neither"));
        assert!(bad(r#"{"frame": 1, "error": "no cloud"}"#).contains("no cloud"));
        let skew = r#"{"frame": 1, "grasps": [{"center": [0, 0, 0.5], "approach": [0, 0, 1], "closing": [0.6, 0, 0.8], "width": 0.05}]}"#;
        assert!(bad(skew).contains("not orthogonal"));
        let long = r#"{"frame": 1, "grasps": [{"center": [0, 0, 0.5], "approach": [0, 0, 2], "closing": [1, 0, 0], "width": 0.05}]}"#;
        assert!(bad(long).contains("approach [0.0, 0.0, 2.0] is not a unit vector"));
        let short = r#"{"frame": 1, "grasps": [{"center": [0, 0, 0.5], "approach": [0, 0, 1], "closing": [0.5, 0, 0], "width": 0.05}]}"#;
        assert!(bad(short).contains("closing [0.5, 0.0, 0.0] is not a unit vector"));
    }

    #[test]
    fn stage_three_grasps_rank_by_score_and_the_tip_is_the_centre() {
        let hand = GripperModel::franka_hand();
        let k = Intrinsics::from_fovy(45.0, 640, 480);
        let grasps = [
            grasp(Some(0.2), None),
            grasp(Some(0.9), Some(2)),
            grasp(None, None),
            grasp(Some(0.7), None),
        ];
        let c = candidates(&grasps, &k, &hand);
        let ranks: Vec<Option<usize>> = c.iter().map(|c| c.rank).collect();
        assert_eq!(ranks, [Some(2), None, Some(3), Some(1)]);
        assert_eq!(c[1].stage, 2);
        assert!(!c[1].is_valid());
        assert_eq!(c[0].tip, Some([0.0, 0.0, 0.5]));
        assert!((c[0].pixel[0] - k.cx).abs() < 1e-9);
    }
}
