//! `edgegrasp eval`: every scene of a suite is generated, settled, rendered
//! with noise and run through the detector; then every stage-1 hypothesis is
//! labelled against the true shapes and executed in MuJoCo from the settled
//! state. One row per hypothesis goes to `candidates.csv`; `summary.json`
//! is computed from those rows alone.

use super::grasp::grasp_from_handle;
use super::label::label;
use super::metrics::{Rate, wilson};
use crate::detector::{Detector, DetectorConfig};
use crate::error::{Error, Result};
use crate::scene::{Suite, generate::generate};
use crate::sim::mujoco::{Data, Model, ObjectKind};
use crate::sim::trial::{Outcome, TrialConfig, run_trial};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Everything an evaluation run is configured by.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalConfig {
    pub detector: DetectorConfig,
    pub trial: TrialConfig,
    /// Friction coefficient of the antipodal test. (default: 0.5)
    pub mu: f64,
    /// Safety cap on hypotheses executed per frame; hitting it is logged. (default: 300)
    pub max_candidates: usize,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            detector: DetectorConfig::default(),
            trial: TrialConfig::default(),
            mu: 0.5,
            max_candidates: 300,
        }
    }
}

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
    /// Rank among the stage-3 survivors.
    pub rank: Option<usize>,
    pub cost: Option<f64>,
    pub a_b: Option<f64>,
    pub a_axis: Option<f64>,
    /// Handle depth (m).
    pub c_z: f64,
    pub width: f64,
    pub label: u8,
    pub label_reason: String,
    pub outcome: Outcome,
    pub success: u8,
    /// Simulated duration of the trial (ms): deterministic, unlike wall time
    /// (which summary.json reports).
    pub trial_ms: f64,
}

/// What one scene gave.
#[derive(Clone, Debug)]
pub struct SceneResult {
    pub index: usize,
    pub rows: Vec<CandidateRow>,
    pub render_ms: f64,
    pub detect_ms: f64,
    pub trial_wall_ms: Vec<f64>,
    /// The per-frame cap was hit.
    pub capped: bool,
    /// Pictures for a person to look at (first scenes only): (file name, PNG).
    pub pictures: Vec<(String, Vec<u8>)>,
}

/// How many scenes of a run keep their colour image and detection overlay.
pub const PICTURED_SCENES: usize = 4;

/// Generates, renders, detects, labels and executes one scene.
pub fn evaluate_scene(suite: &Suite, index: usize, config: &EvalConfig) -> Result<SceneResult> {
    let scene = generate(suite, index)?;
    let t = Instant::now();
    let view = scene.render()?;
    let render_ms = t.elapsed().as_secs_f64() * 1e3;
    let detector = Detector::new(config.detector.clone(), scene.gripper.clone());
    let t = Instant::now();
    let detection = detector.detect(&view.noisy);
    let detect_ms = t.elapsed().as_secs_f64() * 1e3;
    let mut pictures = Vec::new();
    if index < PICTURED_SCENES {
        let color = crate::sensor::canvas::Canvas::from_frame(&view.noisy).png()?;
        let overlay = crate::detector::overlay::overlay(&view.noisy, &detection).png()?;
        pictures.push((format!("scene_{index}_color.png"), color));
        pictures.push((format!("scene_{index}_overlay.png"), overlay));
    }
    let model = Model::from_xml_str(&scene.mjcf())?;
    let world_from_camera = view
        .clean
        .frame
        .world_from_camera
        .expect("rendered frames know their pose");
    let (w, h) = (
        view.clean.frame.width() as i64,
        view.clean.frame.height() as i64,
    );
    let mut candidates: Vec<_> = detection.candidates.iter().collect();
    candidates.sort_by_key(|c| c.id);
    let capped = candidates.len() > config.max_candidates;
    if capped {
        eprintln!(
            "edgegrasp: scene {index}: {} hypotheses, executing the first {}",
            candidates.len(),
            config.max_candidates
        );
        candidates.truncate(config.max_candidates);
    }
    let mut rows = Vec::new();
    let mut trial_wall_ms = Vec::new();
    for c in candidates {
        let (u, v) = (c.pixel[0].round() as i64, c.pixel[1].round() as i64);
        let body = if (0..w).contains(&u) && (0..h).contains(&v) {
            view.clean.segmentation[(v * w + u) as usize] as usize
        } else {
            0
        };
        let target = if body == 0 {
            "world".to_string()
        } else {
            model.name(ObjectKind::Body, body).unwrap_or_default()
        };
        let object = scene
            .objects
            .iter()
            .find(|o| o.body == target)
            .map_or("table".into(), |o| o.def.name.clone());
        let grasp = grasp_from_handle(c, &world_from_camera, &scene.gripper);
        let lab = label(&scene, &grasp, config.mu);
        let mut data = Data::new(&model)?;
        let t = Instant::now();
        let trial = run_trial(&mut data, &scene.gripper, &grasp, &target, &config.trial)?;
        trial_wall_ms.push(t.elapsed().as_secs_f64() * 1e3);
        let f = c.features.as_ref();
        rows.push(CandidateRow {
            scene: index,
            object,
            candidate: c.id,
            stage: c.stage,
            pass_parallel: c.pass_parallel.into(),
            pass_occlusion: c.pass_occlusion.into(),
            rank: c.rank,
            cost: c.cost,
            a_b: f.map(|f| f.a_b),
            a_axis: f.map(|f| f.a_axis),
            c_z: c.center[2],
            width: c.width,
            label: lab.label.into(),
            label_reason: lab.failure.map_or(String::new(), |f| {
                serde_json::to_value(f)
                    .unwrap()
                    .as_str()
                    .unwrap_or("")
                    .to_string()
            }),
            outcome: trial.outcome,
            success: u8::from(trial.outcome == Outcome::Success),
            trial_ms: (trial.simulated_s * 1e3).round(),
        });
    }
    Ok(SceneResult {
        index,
        rows,
        render_ms,
        detect_ms,
        trial_wall_ms,
        capped,
        pictures,
    })
}

/// Median and 95th percentile (ms).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    pub median: f64,
    pub p95: f64,
}

fn spread(mut v: Vec<f64>) -> Spread {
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

/// `summary.json`: the run's numbers, each rate with its Wilson 95 % interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub suite: String,
    pub version: String,
    pub scenes: usize,
    /// Scenes where the detector proposed nothing (left out of success@1).
    pub frames_without_hypotheses: usize,
    /// Scenes that failed to evaluate, with why.
    pub crashed: Vec<String>,
    pub candidates: usize,
    /// True handles among the hypotheses that passed each stage.
    pub precision: BTreeMap<String, Rate>,
    /// at1: the top-ranked handle of each frame with a hypothesis (a frame whose
    /// hypotheses all failed a test fails);
    /// at5: the top five of each frame, pooled; all: every hypothesis.
    pub success: BTreeMap<String, Rate>,
    pub outcomes: BTreeMap<String, usize>,
    /// Per object, precision after each stage (single-object scenes only: the paper's Table 1).
    pub per_object: BTreeMap<String, BTreeMap<String, Rate>>,
    pub timing_ms: BTreeMap<String, Spread>,
}

fn rate(rows: &[&CandidateRow], pick: impl Fn(&CandidateRow) -> bool) -> Rate {
    wilson(
        rows.iter().filter(|r| pick(r)).count() as u64,
        rows.len() as u64,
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
pub fn summarize(suite: &Suite, results: &[SceneResult], crashed: Vec<String>) -> Summary {
    let rows: Vec<&CandidateRow> = results.iter().flat_map(|s| &s.rows).collect();
    let frames = results.len();
    // success@1 over the frames that produced a hypothesis: the frames that
    // candidates.csv knows about, so ablate and sweep recompute the same number.
    let acting = results.iter().filter(|s| !s.rows.is_empty()).count();
    let top1 = results
        .iter()
        .filter(|s| s.rows.iter().any(|r| r.rank == Some(1) && r.success == 1))
        .count();
    let top5: Vec<&CandidateRow> = rows
        .iter()
        .copied()
        .filter(|r| r.rank.is_some_and(|k| k <= 5))
        .collect();
    let mut outcomes = BTreeMap::new();
    for r in &rows {
        *outcomes
            .entry(
                serde_json::to_value(r.outcome)
                    .unwrap()
                    .as_str()
                    .unwrap_or("?")
                    .to_string(),
            )
            .or_insert(0) += 1;
    }
    let single: Vec<&SceneResult> = results
        .iter()
        .filter(|s| {
            suite
                .group_of(s.index)
                .is_some_and(|(g, _)| g.mode == crate::scene::Mode::Single)
        })
        .collect();
    let mut per_object = BTreeMap::new();
    let objects: std::collections::BTreeSet<&str> = single
        .iter()
        .flat_map(|s| s.rows.iter().map(|r| r.object.as_str()))
        .collect();
    for name in objects {
        let of: Vec<&CandidateRow> = single
            .iter()
            .flat_map(|s| &s.rows)
            .filter(|r| r.object == name)
            .collect();
        per_object.insert(name.to_string(), precision(&of));
    }
    let timing_ms = BTreeMap::from([
        (
            "render".to_string(),
            spread(results.iter().map(|s| s.render_ms).collect()),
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
    Summary {
        suite: suite.name.clone(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        scenes: frames,
        frames_without_hypotheses: frames - acting,
        crashed,
        candidates: rows.len(),
        precision: precision(&rows),
        success: BTreeMap::from([
            ("at1".to_string(), wilson(top1 as u64, acting as u64)),
            ("at5".to_string(), rate(&top5, |r| r.success == 1)),
            ("all".to_string(), rate(&rows, |r| r.success == 1)),
        ]),
        outcomes,
        per_object,
        timing_ms,
    }
}

/// Evaluates every scene of a suite in parallel (one MuJoCo model and data
/// per worker), with a progress bar, and writes `candidates.csv` and
/// `summary.json` into `out` under temporary names, renamed when complete.
pub fn evaluate(suite: &Suite, config: &EvalConfig, out: &Path) -> Result<(Summary, Vec<PathBuf>)> {
    use rayon::prelude::*;
    let bar = indicatif::ProgressBar::new(suite.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{bar:30}] {pos}/{len} scenes, {elapsed} elapsed, ETA {eta}",
        )
        .expect("a valid template"),
    );
    bar.set_message(format!("eval {}", suite.name));
    let outcomes: Vec<(usize, Result<SceneResult>)> = (0..suite.len())
        .into_par_iter()
        .map(|i| {
            let r = evaluate_scene(suite, i, config);
            bar.inc(1);
            (i, r)
        })
        .collect();
    bar.finish_and_clear();
    let mut results = Vec::new();
    let mut crashed = Vec::new();
    for (i, r) in outcomes {
        match r {
            Ok(s) => results.push(s),
            Err(e) => crashed.push(format!("scene {i}: {e}")),
        }
    }
    results.sort_by_key(|s| s.index);
    let mut csv = csv::Writer::from_writer(Vec::new());
    for r in results.iter().flat_map(|s| &s.rows) {
        csv.serialize(r)
            .map_err(|e| Error::Output(format!("CSV: {e}")))?;
    }
    let csv = csv
        .into_inner()
        .map_err(|e| Error::Output(format!("CSV: {e}")))?;
    let summary = summarize(suite, &results, crashed);
    let json = serde_json::to_vec_pretty(&summary).expect("summaries serialise");
    let report = super::report::report_md(&summary).into_bytes();
    let pictures: Vec<(&str, Vec<u8>)> = results
        .iter()
        .flat_map(|s| s.pictures.iter().map(|(n, png)| (n.as_str(), png.clone())))
        .collect();
    crate::files::write_files_atomically(&out.join("scenes"), &pictures)?;
    let all_rows: Vec<CandidateRow> = results
        .iter()
        .flat_map(|s| s.rows.iter().cloned())
        .collect();
    crate::files::write_files_atomically(
        &out.join("plots"),
        &[
            ("stages.png", super::plots::stages_plot(&all_rows)?),
            ("outcomes.png", super::plots::outcomes_plot(&all_rows)?),
        ],
    )?;
    let files = crate::files::write_files_atomically(
        out,
        &[
            ("candidates.csv", csv),
            ("summary.json", json),
            ("report.md", report),
        ],
    )?;
    Ok((summary, files))
}
