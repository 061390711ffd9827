//! What a run measured: one row per hypothesis (`candidates.csv`) and the
//! summary computed from the rows alone (`summary.json`). The run writes
//! them; the report, the plots, `ablate`, `sweep` and the nightly gate read
//! them. Data flows one way: run -> rows -> summary -> report, plots, gate.

use super::metrics::{Rate, wilson};
use crate::scene::Suite;
use crate::sim::trial::Outcome;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One stage-1 hypothesis: its verdicts, features, label and trial.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CandidateRow {
    pub scene: usize,
    /// The object under the handle's centre pixel ("table" when none).
    pub object: String,
    pub candidate: usize,
    /// Last stage passed in pipeline order: 1 gap, 2 parallel, 3 occlusion.
    pub stage: u8,
    pub pass_parallel: u8,
    pub pass_occlusion: u8,
    /// Rank among the stage-3 survivors (none for a near duplicate).
    pub rank: Option<usize>,
    /// The better handle (candidate id) this one nearly duplicates.
    pub duplicate_of: Option<usize>,
    /// The segment the handle lies on, and its centre's distance from the
    /// segment's centroid (m): the ranking's tie rule and duplicate test.
    pub segment: u32,
    pub centre_offset: f64,
    pub cost: Option<f64>,
    pub a_b: Option<f64>,
    pub a_axis: Option<f64>,
    /// Handle centre c (m, camera frame; c_z is its depth) and closing axis a.
    pub center_x: f64,
    pub center_y: f64,
    pub c_z: f64,
    pub closing_x: f64,
    pub closing_y: f64,
    pub closing_z: f64,
    pub width: f64,
    /// How far the fingers reach below the handle's top (m).
    pub grasp_depth: f64,
    /// cos of the angle between the approach and straight down (1: from above).
    pub approach_down: f64,
    pub label: u8,
    pub label_reason: String,
    /// With a `collision` label: which part of the open hand meets what
    /// first, as `palm|finger:table|target|other` (other: another object).
    #[serde(default)]
    pub collision_with: String,
    /// With a `collision` label: how deep that part enters (m, to 0.1 mm,
    /// at most 2 cm); empty otherwise.
    #[serde(default)]
    pub collision_depth: Option<f64>,
    pub outcome: Outcome,
    pub success: u8,
    /// Simulated duration of the trial (ms): deterministic, unlike wall time
    /// (which summary.json reports).
    pub trial_ms: f64,
    /// The detector that proposed it (stages mean that detector's stages):
    /// `edge`, `pas_platt`, or an external detector's `--detector-name`
    /// (`edge` in files written before the column).
    #[serde(default = "edge_detector")]
    pub detector: String,
    /// With `--engine both`: the trial's outcome in rapier3d (`outcome` is MuJoCo's).
    #[serde(default)]
    pub outcome_rapier: Option<Outcome>,
    #[serde(default)]
    pub success_rapier: Option<u8>,
}

/// Median and 95th percentile (ms).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    pub median: f64,
    pub p95: f64,
}

pub(crate) fn spread(mut v: Vec<f64>) -> Spread {
    if v.is_empty() {
        return Spread {
            median: 0.0,
            p95: 0.0,
        };
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    Spread {
        median: at(0.5),
        p95: at(0.95),
    }
}

impl CandidateRow {
    /// What the detector's ranking needs of this row.
    pub fn rank_input(&self) -> crate::detector::cost::RankInput {
        crate::detector::cost::RankInput {
            id: self.candidate,
            segment: self.segment,
            lines: self.a_b.zip(self.a_axis),
            c_z: self.c_z,
            centre_offset: self.centre_offset,
            center: [self.center_x, self.center_y, self.c_z],
            closing: [self.closing_x, self.closing_y, self.closing_z],
        }
    }
}

/// What one scene measured: its rows and wall timings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneRecord {
    pub index: usize,
    /// A single-object scene (the per-object table counts it).
    pub single: bool,
    /// The objects on the table (their definitions' names).
    pub objects: Vec<String>,
    pub rows: Vec<CandidateRow>,
    /// Compiling the scene's model, which renders and runs its trials.
    #[serde(default)]
    pub compile_ms: f64,
    /// Rendering its camera: GL set-up for the model, draw and read-back.
    pub render_ms: f64,
    /// The sensor noise on the render.
    #[serde(default)]
    pub noise_ms: f64,
    pub detect_ms: f64,
    pub trial_wall_ms: Vec<f64>,
    /// Wall time of each rapier3d trial (with `--engine both`).
    pub rapier_trial_wall_ms: Vec<f64>,
    /// Largest object displacement (m) of the settled scene held 1 s in
    /// rapier3d (with `--engine rapier` or `both`).
    pub rapier_drift_m: Option<f64>,
    /// Why an external detector gave nothing for this frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detector_error: Option<String>,
}

/// A detector as runs name it: an external detector's own name, else
/// `edge` or `pas_platt` (as `--detector` spells them).
pub fn detector_label(kind: crate::baselines::DetectorKind, name: Option<&str>) -> &str {
    name.unwrap_or(super::compare::name(kind))
}

impl Summary {
    /// [`detector_label`] of the detector that ran.
    pub fn detector_label(&self) -> &str {
        detector_label(self.detector, self.detector_name.as_deref())
    }
}

fn default_timestep() -> f64 {
    crate::sim::trial::DEFAULT_TIMESTEP
}

fn edge_detector() -> String {
    "edge".to_string()
}

/// A frame an external detector gave no answer for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameError {
    pub scene: usize,
    pub reason: String,
}

/// A scene that failed to evaluate: its error's kind and message.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Crash {
    pub scene: usize,
    /// [`crate::Error::kind`]: input, mujoco, gl, io, ...
    pub kind: String,
    pub message: String,
}

impl std::fmt::Display for Crash {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "scene {} ({}): {}", self.scene, self.kind, self.message)
    }
}

/// `summary.json`: the run's numbers, each rate with its Wilson 95 % interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Summary {
    pub suite: String,
    /// sha256 of the suite file's text: the scenes this run saw.
    pub suite_sha256: String,
    pub version: String,
    /// The detector that ran, and sha256 of its configuration (JSON).
    #[serde(default)]
    pub detector: crate::baselines::DetectorKind,
    #[serde(default)]
    pub detector_config_sha256: String,
    /// An external detector's `--detector-name`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detector_name: Option<String>,
    pub scenes: usize,
    /// Frames an external detector gave no answer for, with why (each a failed pick).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub detector_errors: Vec<FrameError>,
    /// Scenes where the detector proposed nothing (failed picks in success@1).
    pub frames_without_hypotheses: usize,
    /// Scenes that failed to evaluate, with why.
    pub crashed: Vec<Crash>,
    pub candidates: usize,
    /// True handles among the hypotheses that passed each stage.
    pub precision: BTreeMap<String, Rate>,
    /// at1: the top-ranked handle of every frame (a frame without a valid
    /// handle fails: the robot has nothing to execute);
    /// at5: the top five of each frame, pooled; all: every hypothesis.
    pub success: BTreeMap<String, Rate>,
    /// Frames with at least one valid handle.
    pub coverage: Rate,
    pub outcomes: BTreeMap<String, usize>,
    /// Per object, single-object scenes only (the paper's Table 1): precision
    /// after each stage (stage1..3), and over that object's frames `coverage`
    /// and `at1` (success@1), so an object the detector never proposes a
    /// handle on shows too.
    pub per_object: BTreeMap<String, BTreeMap<String, Rate>>,
    pub timing_ms: BTreeMap<String, Spread>,
    /// The engine that executed the trials, and with `both` how far
    /// MuJoCo and rapier3d agree.
    #[serde(default)]
    pub engine: super::engines::Engine,
    /// MuJoCo's time step in the trials (s; 2 ms in summaries written before it was recorded).
    #[serde(default = "default_timestep")]
    pub trial_timestep_s: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub engines: Option<super::engines::EnginesSummary>,
    /// Set on a shard's run (`eval --shard K/N`): which scenes it holds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<super::run::Shard>,
    /// Every gated rate scene by scene, for the nightly gate's paired tests
    /// (absent from summaries written before it existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub per_scene: Option<PerScene>,
}

/// The gated rates of a run scene by scene: what a paired test needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerScene {
    /// The scenes' indices, in the order of the counts.
    pub scenes: Vec<usize>,
    /// Per gated rate (named as [`gated`] names it): `[k, n]` per scene.
    pub counts: BTreeMap<String, Vec<[u64; 2]>>,
}

/// The rates the nightly gate compares, by name: `precision.stage1`, ...,
/// `success.at1`, ..., `coverage`.
pub fn gated(
    precision: &BTreeMap<String, Rate>,
    success: &BTreeMap<String, Rate>,
    coverage: Rate,
) -> BTreeMap<String, Rate> {
    let group = |name: &str, rates: &BTreeMap<String, Rate>| {
        rates
            .iter()
            .map(|(k, r)| (format!("{name}.{k}"), *r))
            .collect::<Vec<_>>()
    };
    group("precision", precision)
        .into_iter()
        .chain(group("success", success))
        .chain(std::iter::once(("coverage".to_string(), coverage)))
        .collect()
}

/// Precision by stage, success (at1, at5, all) and coverage of these scenes.
fn headline(results: &[&SceneRecord]) -> (BTreeMap<String, Rate>, BTreeMap<String, Rate>, Rate) {
    let rows: Vec<&CandidateRow> = results.iter().flat_map(|s| &s.rows).collect();
    let top5: Vec<&CandidateRow> = rows
        .iter()
        .copied()
        .filter(|r| r.rank.is_some_and(|k| k <= 5))
        .collect();
    let success = BTreeMap::from([
        ("at1".to_string(), frame_rate(results, picks)),
        ("at5".to_string(), rate(&top5, |r| r.success == 1)),
        ("all".to_string(), rate(&rows, |r| r.success == 1)),
    ]);
    (precision(&rows), success, frame_rate(results, covers))
}

/// Each scene's gated rates as counts.
fn per_scene(results: &[SceneRecord]) -> PerScene {
    let mut counts: BTreeMap<String, Vec<[u64; 2]>> = BTreeMap::new();
    for s in results {
        let (p, sr, c) = headline(&[s]);
        for (name, r) in gated(&p, &sr, c) {
            counts.entry(name).or_default().push([r.successes(), r.n]);
        }
    }
    PerScene {
        scenes: results.iter().map(|s| s.index).collect(),
        counts,
    }
}

fn rate(rows: &[&CandidateRow], pick: impl Fn(&CandidateRow) -> bool) -> Rate {
    wilson(
        rows.iter().filter(|r| pick(r)).count() as u64,
        rows.len() as u64,
    )
}

/// A frame with at least one valid handle.
fn covers(s: &SceneRecord) -> bool {
    s.rows.iter().any(|r| r.rank.is_some())
}

/// A frame whose top-ranked handle succeeded in physics.
fn picks(s: &SceneRecord) -> bool {
    s.rows.iter().any(|r| r.rank == Some(1) && r.success == 1)
}

/// The share of frames for which `pick` holds.
fn frame_rate(frames: &[&SceneRecord], pick: fn(&SceneRecord) -> bool) -> Rate {
    wilson(
        frames.iter().filter(|s| pick(s)).count() as u64,
        frames.len() as u64,
    )
}

/// Precision after each stage over a set of rows.
fn precision(rows: &[&CandidateRow]) -> BTreeMap<String, Rate> {
    let stage =
        |s: u8| -> Vec<&CandidateRow> { rows.iter().copied().filter(|r| r.stage >= s).collect() };
    [("stage1", 1), ("stage2", 2), ("stage3", 3)]
        .into_iter()
        .map(|(k, s)| (k.to_string(), rate(&stage(s), |r| r.label == 1)))
        .collect()
}

/// The summary of a run, from its rows (and the scenes' timings).
pub fn summarize(suite: &Suite, results: &[SceneRecord], crashed: Vec<Crash>) -> Summary {
    summarize_as(&suite.name, &suite.sha256, results, crashed)
}

/// [`summarize`] for the suite of that name and content hash.
pub fn summarize_as(
    suite: &str,
    suite_sha256: &str,
    results: &[SceneRecord],
    crashed: Vec<Crash>,
) -> Summary {
    let rows: Vec<&CandidateRow> = results.iter().flat_map(|s| &s.rows).collect();
    let all: Vec<&SceneRecord> = results.iter().collect();
    let frames = results.len();
    // success@1 over every frame: a frame without a valid handle is a failed pick.
    let acting = results.iter().filter(|s| !s.rows.is_empty()).count();
    let (by_stage, success, coverage) = headline(&all);
    let mut outcomes = BTreeMap::new();
    for r in &rows {
        *outcomes.entry(r.outcome.as_str().to_string()).or_insert(0) += 1;
    }
    let single: Vec<&SceneRecord> = results.iter().filter(|s| s.single).collect();
    let mut per_object = BTreeMap::new();
    let objects: std::collections::BTreeSet<&str> = single
        .iter()
        .flat_map(|s| s.objects.iter().map(String::as_str))
        .collect();
    for name in objects {
        let frames: Vec<&SceneRecord> = single
            .iter()
            .copied()
            .filter(|s| s.objects.iter().any(|o| o == name))
            .collect();
        let of: Vec<&CandidateRow> = frames
            .iter()
            .flat_map(|s| &s.rows)
            .filter(|r| r.object == name)
            .collect();
        let mut table = precision(&of);
        table.insert("coverage".into(), frame_rate(&frames, covers));
        table.insert("at1".into(), frame_rate(&frames, picks));
        per_object.insert(name.to_string(), table);
    }
    let timing_ms = BTreeMap::from([
        (
            "compile".to_string(),
            spread(results.iter().map(|s| s.compile_ms).collect()),
        ),
        (
            "render".to_string(),
            spread(results.iter().map(|s| s.render_ms).collect()),
        ),
        (
            "noise".to_string(),
            spread(results.iter().map(|s| s.noise_ms).collect()),
        ),
        (
            "detect".to_string(),
            spread(results.iter().map(|s| s.detect_ms).collect()),
        ),
        (
            "trial".to_string(),
            spread(
                results
                    .iter()
                    .flat_map(|s| s.trial_wall_ms.iter().copied())
                    .collect(),
            ),
        ),
    ]);
    let mut timing_ms = timing_ms;
    let rapier_ms: Vec<f64> = results
        .iter()
        .flat_map(|s| s.rapier_trial_wall_ms.iter().copied())
        .collect();
    if !rapier_ms.is_empty() {
        timing_ms.insert("trial_rapier".to_string(), spread(rapier_ms));
    }
    let drifts: Vec<f64> = results.iter().filter_map(|s| s.rapier_drift_m).collect();
    Summary {
        suite: suite.to_string(),
        suite_sha256: suite_sha256.to_string(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        detector: Default::default(),
        detector_config_sha256: String::new(),
        detector_name: None,
        scenes: frames,
        detector_errors: results
            .iter()
            .filter_map(|s| {
                s.detector_error.as_ref().map(|reason| FrameError {
                    scene: s.index,
                    reason: reason.clone(),
                })
            })
            .collect(),
        frames_without_hypotheses: frames - acting,
        crashed,
        candidates: rows.len(),
        precision: by_stage,
        success,
        coverage,
        outcomes,
        per_object,
        timing_ms,
        engine: Default::default(),
        trial_timestep_s: default_timestep(),
        engines: super::engines::summarize(&rows, &drifts),
        shard: None,
        per_scene: (!results.is_empty()).then(|| per_scene(results)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(scene: usize, object: &str, rank: Option<usize>, success: u8) -> CandidateRow {
        CandidateRow {
            scene,
            object: object.into(),
            candidate: 0,
            stage: if rank.is_some() { 3 } else { 1 },
            pass_parallel: u8::from(rank.is_some()),
            pass_occlusion: u8::from(rank.is_some()),
            rank,
            duplicate_of: None,
            segment: 0,
            centre_offset: 0.0,
            cost: None,
            a_b: None,
            a_axis: None,
            center_x: 0.0,
            center_y: 0.0,
            c_z: 0.5,
            closing_x: 1.0,
            closing_y: 0.0,
            closing_z: 0.0,
            width: 0.03,
            grasp_depth: 0.02,
            approach_down: 1.0,
            label: success,
            label_reason: String::new(),
            collision_with: String::new(),
            collision_depth: None,
            outcome: if success == 1 {
                Outcome::Success
            } else {
                Outcome::Slipped
            },
            success,
            trial_ms: 0.0,
            detector: "edge".into(),
            outcome_rapier: None,
            success_rapier: None,
        }
    }

    fn scene(index: usize, object: &str, rows: Vec<CandidateRow>) -> SceneRecord {
        SceneRecord {
            single: true,
            rapier_trial_wall_ms: Vec::new(),
            rapier_drift_m: None,
            detector_error: None,
            index,
            objects: vec![object.into()],
            rows,
            compile_ms: 0.0,
            render_ms: 0.0,
            noise_ms: 0.0,
            detect_ms: 0.0,
            trial_wall_ms: Vec::new(),
        }
    }

    /// Four single-object frames: a soap bar picked, a soap bar whose only
    /// handle slipped, a battery with a rejected hypothesis, a battery with
    /// none at all. Per object and overall, coverage and success@1 count
    /// every frame, also the one without a row.
    #[test]
    fn coverage_and_success_at_1_count_frames_without_handles() {
        let suite = Suite::from_toml(
            "name = \"t\"\nseed = 1\n[[groups]]\nmode = \"single\"\nscenes = 4\nobjects = 1\nobject_set = [\"paper\"]\n",
        )
        .unwrap();
        let records = vec![
            scene(0, "soap_bar", vec![row(0, "soap_bar", Some(1), 1)]),
            scene(1, "soap_bar", vec![row(1, "soap_bar", Some(1), 0)]),
            scene(2, "battery", vec![row(2, "battery", None, 0)]),
            scene(3, "battery", Vec::new()),
        ];
        let s = summarize(&suite, &records, Vec::new());
        let (at1, coverage) = (&s.success["at1"], &s.coverage);
        assert_eq!((at1.n, coverage.n), (4, 4));
        assert!((at1.rate - 0.25).abs() < 1e-12 && (coverage.rate - 0.5).abs() < 1e-12);
        let soap = &s.per_object["soap_bar"];
        assert!((soap["coverage"].rate - 1.0).abs() < 1e-12);
        assert!((soap["at1"].rate - 0.5).abs() < 1e-12);
        let battery = &s.per_object["battery"];
        assert_eq!((battery["coverage"].n, battery["stage1"].n), (2, 1));
        assert_eq!(battery["coverage"].rate, 0.0);
        assert_eq!(s.frames_without_hypotheses, 1);
    }
}
