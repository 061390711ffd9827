//! The edge-based grasp-handle detector of Kundu & Kumar, stage by stage.
//! It sees a [`Frame`] and nothing else: the same on a rendered frame and on
//! a real sensor's. `Detector::detect` reads as the paper's flow diagram.
//!
//! Flow: organized cloud and normals -> the support plane (RANSAC) ->
//! region-growing segments -> stage 1 gap hypotheses with the whole hand ->
//! colour and depth edges -> stage 2 boundary lines, parallel and axis tests
//! -> stage 3 occlusion filter -> cost and ranking.
//!
//! Departures from the paper, each for a reason:
//! - A support model (`support.rs`): the paper assumes segments "belong to the
//!   object"; a single frame also shows the table, so the dominant plane is
//!   found, its segments get no hypotheses and its half-space is solid.
//! - Where PCA's in-plane axes are arbitrary (a square face: equal
//!   variances), a segment takes the sides of its minimum-area bounding
//!   rectangle as its axes (`pca_ambiguous_ratio`), so a cube is closed
//!   across a face, not across its diagonal.
//! - Stage 1 checks the whole hand theta = (l, t, w, d) and the palm at the
//!   grasp, as Pas & Platt's hand search does, and asks the fingers to reach
//!   past the object's widest part (or to the support), not a fixed depth:
//!   fingers that close above a cylinder's axis squeeze it out. Gaps are
//!   first sought for the fingers' full length l (or down to the support),
//!   so a grasp goes as deep as the free space allows. The palm is checked
//!   from its face (stage 1 at the grasp, stage 3 along the approach); only
//!   the handle's own top in the fingers' strip (between them, within their
//!   width), up to a gap margin above it, is exempt as its sensor noise.
//! - Fixed structure: a segment longer than `max_object_length` (a bin's
//!   wall or rim, a table edge), and any piece noise broke off it (coplanar,
//!   within `structure_join_distance`), gets no hypotheses.
//! - The free gap is searched outwards from the segment's edge rather than
//!   placed at it (the object's own sides and crease band are no obstacle).
//! - Stage 2's E_s are the object's silhouette points between the free gaps
//!   (the outermost along a in each 1-px bin along f), not the eroded
//!   segment boundary; E_v keeps those with a corresponding colour or depth
//!   edge (eq. rs); each line is fitted robustly in the handle's surface and
//!   drawn at its top, and the Fig. 3b perpendicularity of the closing axis
//!   is a verdict (`axis_max_deg`), not only the cost's a_axis.
//! - The occlusion "mask" is built in 3-D (the fingers' and palm's swept
//!   boxes), and the swept volume may not enter the support.
//! - Ranking: c_z is min-max normalised over max(z range, `c_z_min_range`);
//!   costs within `cost_resolution` tie and the handle nearer its segment's
//!   middle wins; near duplicates (same segment, centres within a finger
//!   width, axes within 10 deg) get no rank. `ablate` and `sweep` use the
//!   same function (`cost::rank`).
//! - The handle carries its pre-grasp opening (width + 2 gap margins, at most d;
//!   the width fits d with `opening_clearance` each side, so an object
//!   nearly as wide as d is taken with the hand fully open). It also carries
//!   its top (how far the strip's highest point stands above c along n):
//!   c lies on the segment's mean surface, below the top of a curved face,
//!   and the grasp depth is measured from the top (`eval::grasp`).
//! - Unseen space: a finger slab at the grasp more than
//!   `max_unseen_fraction` hidden behind observed surfaces fails stage 1,
//!   and a finger's or the palm's swept box as much hidden fails stage 3.
//!   The gap search places a finger beyond an object's shadow where the
//!   opening allows; a side that widens out of view must be passed down to
//!   the support. Not built: bin walls as planes (a wall broken by noise
//!   into pieces none of which is longer than `max_object_length` still
//!   gets hypotheses); a side that goes out of view while still widening
//!   only slightly (a lying cylinder as wide as d, seen obliquely, is
//!   measured 2-3 mm narrow a side).
//! - A support plane camera.json names (`support_plane`, a calibrated
//!   table) replaces the RANSAC plane.
//! - An optional region of interest (`roi`, a box in the camera frame)
//!   stands for the paper's object bounding box.
//!
//! One numbering everywhere (code, CSV, reports): stage 1 is the gap test
//! (the paper's criterion 1), stage 2 the parallel test (criterion 3), stage 3
//! the occlusion filter (criterion 2); segmentation and ranking are steps,
//! not stages. Every stage-1 hypothesis goes through every later test (no
//! short-circuit) and keeps each test's own verdict, so any combination of
//! stages can be evaluated afterwards from the output alone.

pub mod boundary;
pub mod cloud;
pub mod config;
pub mod cost;
pub mod edges;
pub mod gap;
pub mod handle;
pub mod occlusion;
pub mod output;
pub mod overlay;
pub mod segments;
pub mod support;

pub use config::{DetectorConfig, Roi, Stages};
pub use cost::Features;

use crate::geometry::line::Line2;
use crate::gripper::GripperModel;
use crate::sensor::Frame;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// One stage-1 hypothesis with every test's verdict, its features and rank.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    pub id: usize,
    /// The segment it lies on.
    pub segment: u32,
    /// 1-based rank among the valid handles (all enabled tests passed); None otherwise.
    pub rank: Option<usize>,
    /// The last stage passed in pipeline order: 1 gap, 2 parallel, 3 occlusion.
    pub stage: u8,
    pub pass_gap: bool,
    pub pass_parallel: bool,
    pub pass_occlusion: bool,
    /// Why the first failing test failed.
    pub rejected: Option<String>,
    /// A valid handle that nearly duplicates a better one (its id) has no rank.
    #[serde(default)]
    pub duplicate_of: Option<usize>,
    /// What the gap test found against this hypothesis, also when the gap
    /// stage is switched off (None: nothing).
    #[serde(default)]
    pub gap_finding: Option<String>,
    /// How deep the fingers must reach (past the widest part), m; None where
    /// a side widens out of view, so only the support would do.
    #[serde(default)]
    pub required_depth: Option<f64>,
    /// f_c; None when a side has no boundary line (it ranks last).
    pub cost: Option<f64>,
    pub features: Option<Features>,
    /// c: handle centre (m, camera frame).
    pub center: [f64; 3],
    /// The approach direction, -n (unit, camera frame).
    pub approach: [f64; 3],
    /// a: the closing axis (unit, camera frame).
    pub closing: [f64; 3],
    /// f = n x a (unit, camera frame).
    pub finger: [f64; 3],
    /// c in the image (px).
    pub pixel: [f64; 2],
    /// Object width along a at c (m).
    pub width: f64,
    /// r of h = (c, f, n, a, r): the handle's radius, half the object's width
    /// between the silhouette contacts (half `width` when a side has none), m.
    #[serde(default)]
    pub radius: f64,
    /// The pre-grasp opening: the width plus a gap margin each side, at most d (m).
    #[serde(default)]
    pub opening: f64,
    /// How far the fingers reach below the handle's top (m).
    pub grasp_depth: f64,
    /// How far the handle's top stands above c along n (m): c lies on the
    /// segment's mean surface, which on a curved face is below its top, and
    /// `grasp_depth` is measured from the top.
    #[serde(default)]
    pub top: f64,
    /// Where the fingertips go (camera frame), when the detector says so
    /// itself (an external one); otherwise `grasp_depth` below the top.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tip: Option<[f64; 3]>,
    /// Distance of c from its segment's centroid, in the surface (m).
    pub centre_offset: f64,
    /// l+ and l- (px), when both were fitted.
    pub lines: Option<[Line2; 2]>,
    /// |E_s| and |E_v| on the + and - sides.
    pub boundary_points: [usize; 2],
    pub kept_points: [usize; 2],
    /// Where the fingers close from along a (m from c).
    pub contacts: [f64; 2],
    /// Points found in the swept gripper volume.
    pub points_in_path: usize,
}

impl Candidate {
    /// Passed every enabled test.
    pub fn is_valid(&self) -> bool {
        self.pass_gap && self.pass_parallel && self.pass_occlusion
    }

    /// What the ranking needs of this candidate.
    pub fn rank_input(&self) -> cost::RankInput {
        cost::RankInput {
            id: self.id,
            segment: self.segment,
            lines: self.features.map(|f| (f.a_b, f.a_axis)),
            c_z: self.center[2],
            centre_offset: self.centre_offset,
            center: self.center,
            closing: self.closing,
        }
    }
}

/// Milliseconds spent in each stage of one frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    pub cloud_ms: f64,
    pub segments_ms: f64,
    pub gap_ms: f64,
    pub edges_ms: f64,
    pub boundary_ms: f64,
    pub occlusion_ms: f64,
    pub cost_ms: f64,
    pub total_ms: f64,
}

/// The detector's answer for one frame.
#[derive(Clone, Debug)]
pub struct Detection {
    /// All hypotheses: the valid handles by rank first, then the rest by id.
    pub candidates: Vec<Candidate>,
    pub timings: Timings,
    pub valid_points: usize,
    /// Intermediate results, for the pictures.
    pub segmentation: segments::Segmentation,
    pub edges: edges::Edges,
    pub cloud: cloud::Cloud,
    /// Each candidate's gap hypothesis and boundary evidence, by id.
    pub hypotheses: Vec<gap::GapHypothesis>,
    pub boundaries: Vec<boundary::BoundaryLines>,
    /// The support plane, when one was found.
    pub support: Option<support::Support>,
}

impl Detection {
    /// The valid handles, best first.
    pub fn handles(&self) -> impl Iterator<Item = &Candidate> {
        self.candidates.iter().filter(|c| c.rank.is_some())
    }
}

/// The detector: a configuration, a hand, and how many threads one frame may use.
#[derive(Clone, Debug)]
pub struct Detector {
    pub config: DetectorConfig,
    pub hand: GripperModel,
    /// Threads for one frame (`detect --threads`; 1: the calling thread
    /// alone, as `eval` runs it, one scene a thread). The output is the same
    /// for any number.
    pub threads: usize,
}

fn ms_since(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// `f` of 0..n in order, spread over rayon's current pool when `parallel`:
/// the same values either way.
pub(crate) fn ordered_map<R: Send>(
    parallel: bool,
    n: usize,
    f: impl Fn(usize) -> R + Sync + Send,
) -> Vec<R> {
    use rayon::prelude::*;
    if parallel {
        (0..n).into_par_iter().map(f).collect()
    } else {
        (0..n).map(f).collect()
    }
}

impl Detector {
    pub fn new(config: DetectorConfig, hand: GripperModel) -> Detector {
        Detector {
            config,
            hand,
            threads: 1,
        }
    }

    /// The same detector on `threads` threads for each frame.
    pub fn with_threads(self, threads: usize) -> Detector {
        Detector {
            threads: threads.max(1),
            ..self
        }
    }

    /// Runs the whole pipeline on one frame (on the calling thread alone
    /// when a pool of `threads` cannot be made).
    pub fn detect(&self, frame: &Frame) -> Detection {
        if self.threads > 1
            && let Ok(pool) = rayon::ThreadPoolBuilder::new()
                .num_threads(self.threads)
                .build()
        {
            return pool.install(|| self.run(frame, true));
        }
        self.run(frame, false)
    }

    /// The pipeline; with `parallel`, rows, segments and hypotheses are
    /// spread over rayon's current pool, and the edges are found while the
    /// segments grow.
    fn run(&self, frame: &Frame, parallel: bool) -> Detection {
        let (cfg, hand) = (&self.config, &self.hand);
        let start = Instant::now();
        let mut timings = Timings::default();

        let t = Instant::now();
        let cloud = cloud::build_cloud_on(frame, cfg, parallel);
        timings.cloud_ms = ms_since(t);

        // The segments, support and gap test on one side, the edges on the other.
        let shapes = || {
            let t = Instant::now();
            let segmentation = segments::grow_segments(&cloud, cfg);
            let segments_ms = ms_since(t);
            let t = Instant::now();
            let support = match frame.support_plane {
                Some(plane) if cfg.stages.support => {
                    Some(support::named_support(&cloud, plane, cfg))
                }
                _ => support::find_support(&cloud, cfg),
            };
            let hypotheses = gap::gap_hypotheses_on(
                &cloud,
                &segmentation.segments,
                support.as_ref(),
                hand,
                cfg,
                parallel,
            );
            (segmentation, support, hypotheses, segments_ms, ms_since(t))
        };
        let edges = || {
            let t = Instant::now();
            (edges::detect_edges(frame, &cloud, cfg), ms_since(t))
        };
        let ((segmentation, support, hypotheses, segments_ms, gap_ms), (edges, edges_ms)) =
            if parallel {
                rayon::join(shapes, edges)
            } else {
                (shapes(), edges())
            };
        timings.segments_ms = segments_ms;
        timings.gap_ms = gap_ms;
        timings.edges_ms = edges_ms;

        let t = Instant::now();
        let lines = ordered_map(parallel, hypotheses.len(), |k| {
            boundary::boundary_lines(&cloud, &edges, &hypotheses[k], support.as_ref(), hand, cfg)
        });
        timings.boundary_ms = ms_since(t);

        let t = Instant::now();
        let occlusions = ordered_map(parallel, hypotheses.len(), |k| {
            occlusion::occlusion_filter(
                &cloud,
                &hypotheses[k],
                &lines[k],
                support.as_ref(),
                hand,
                cfg,
            )
        });
        timings.occlusion_ms = ms_since(t);

        let t = Instant::now();
        let candidates = rank(
            &cloud,
            &segmentation.segments,
            &hypotheses,
            &lines,
            &occlusions,
            hand.max_opening,
            cfg,
        );
        timings.cost_ms = ms_since(t);
        timings.total_ms = ms_since(start);

        let valid_points = cloud.valid_points();
        Detection {
            candidates,
            timings,
            valid_points,
            segmentation,
            edges,
            cloud,
            hypotheses,
            boundaries: lines,
            support,
        }
    }
}

/// Assembles the candidates, computes the features and cost, and ranks the valid ones.
fn rank(
    cloud: &cloud::Cloud,
    segments: &[segments::Segment],
    hypotheses: &[gap::GapHypothesis],
    lines: &[boundary::BoundaryLines],
    occlusions: &[occlusion::Occlusion],
    hand_opening: f64,
    cfg: &DetectorConfig,
) -> Vec<Candidate> {
    let k = &cloud.intrinsics;
    let mut out: Vec<Candidate> = hypotheses
        .iter()
        .zip(lines)
        .zip(occlusions)
        .enumerate()
        .map(|(id, ((h, l), o))| {
            let segment = &segments[h.segment as usize];
            candidate(id, (h, l, o), segment, k, hand_opening, cfg)
        })
        .collect();
    // c_z is normalised over the valid handles (over all with features when
    // none is valid); the ranking is the one `ablate` and `sweep` use.
    let params = cost::RankParams::from_config(cfg);
    let inputs: Vec<cost::RankInput> = out.iter().map(Candidate::rank_input).collect();
    let valid: Vec<usize> = (0..out.len()).filter(|&i| out[i].is_valid()).collect();
    let valid_inputs: Vec<cost::RankInput> = valid.iter().map(|&i| inputs[i]).collect();
    let range = match cost::depth_range(&valid_inputs) {
        (lo, hi) if lo <= hi => (lo, hi),
        _ => cost::depth_range(&inputs),
    };
    for (c, cost) in out.iter_mut().zip(cost::costs(&inputs, range, &params)) {
        c.cost = cost;
        if let Some(f) = &mut c.features {
            f.c_z_norm = cost::normalise_depth(f.c_z, range, cfg.c_z_min_range);
        }
    }
    let ranking = cost::rank(&valid_inputs, range, &params);
    for (r, &k) in ranking.order.iter().enumerate() {
        out[valid[k]].rank = Some(r + 1);
    }
    for (k, twin) in ranking.duplicate_of.into_iter().enumerate() {
        out[valid[k]].duplicate_of = twin;
    }
    out.sort_by_key(|c| (c.rank.unwrap_or(usize::MAX), c.id));
    out
}

/// One hypothesis with every test's verdict, the first rejection's reason,
/// its features and the handle's geometry (cost and rank still to come).
fn candidate(
    id: usize,
    (h, l, o): (
        &gap::GapHypothesis,
        &boundary::BoundaryLines,
        &occlusion::Occlusion,
    ),
    segment: &segments::Segment,
    k: &crate::sensor::Intrinsics,
    hand_opening: f64,
    cfg: &DetectorConfig,
) -> Candidate {
    let f = &h.frame;
    let c = f.center;
    let gap_finding = h.reason(cfg.gap_noise_points, cfg.max_unseen_fraction);
    let rejected = if !h.pass_gap {
        gap_finding.clone()
    } else if !l.pass_parallel {
        l.reason.clone()
    } else if !o.pass_occlusion && o.enters_support {
        Some("occlusion: the approach path enters the support".to_string())
    } else if !o.pass_occlusion && o.points_in_path > cfg.occlusion_noise_points {
        Some(format!(
            "occlusion: {} points in the gripper's approach path",
            o.points_in_path
        ))
    } else if !o.pass_occlusion {
        Some(format!(
            "occlusion: the approach path is {:.0} % / {:.0} % / {:.0} % unseen (+a finger, -a finger, palm)",
            100.0 * o.unseen[0],
            100.0 * o.unseen[1],
            100.0 * o.unseen[2]
        ))
    } else {
        None
    };
    // Test verdicts of switched-off stages already read true.
    let features = l.lines().map(|(plus, minus)| {
        let (a_b, a_axis) = cost::line_features(&plus, &minus, f.closing_in_image(k));
        Features {
            a_b,
            a_axis,
            c_z: c.z,
            c_z_norm: 0.0,
        }
    });
    Candidate {
        id,
        segment: h.segment,
        rank: None,
        stage: if !l.pass_parallel {
            1
        } else if !o.pass_occlusion {
            2
        } else {
            3
        },
        pass_gap: h.pass_gap,
        pass_parallel: l.pass_parallel,
        pass_occlusion: o.pass_occlusion,
        rejected,
        duplicate_of: None,
        gap_finding,
        required_depth: h.required_depth.is_finite().then_some(h.required_depth),
        cost: None,
        features,
        center: c.into(),
        approach: (-f.normal).into(),
        closing: f.closing.into(),
        finger: f.finger.into(),
        pixel: k.pixel(&c),
        width: h.width,
        radius: match (l.sides[0].contact, l.sides[1].contact) {
            (Some(plus), Some(minus)) => (plus - minus) / 2.0,
            _ => h.width / 2.0,
        },
        opening: (h.width + 2.0 * cfg.gap_margin).min(hand_opening),
        grasp_depth: h.grasp_depth,
        top: h.top,
        tip: None,
        centre_offset: {
            let d = c - segment.centroid;
            (d - f.normal * d.dot(&f.normal)).norm()
        },
        lines: l.lines().map(|(p, m)| [p, m]),
        boundary_points: [l.sides[0].boundary_points, l.sides[1].boundary_points],
        kept_points: [l.sides[0].kept.len(), l.sides[1].kept.len()],
        contacts: o.contacts,
        points_in_path: o.points_in_path,
    }
}
