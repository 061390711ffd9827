//! `edgegrasp eval`: every scene of a suite is generated, settled, rendered
//! with noise and run through the detector; then every stage-1 hypothesis is
//! labelled against the true shapes and executed in MuJoCo from the settled
//! state. One row per hypothesis goes to `candidates.csv`; `summary.json`
//! is computed from those rows alone.

use super::engines::Engine;
use super::grasp::grasp_from_handle;
use super::label::label;
use super::summary::{CandidateRow, Crash, SceneRecord, Summary};
use crate::baselines::DetectorKind;
use crate::baselines::pas_platt::{PasPlatt, PasPlattConfig};
use crate::detector::{Candidate, Detector, DetectorConfig};
use crate::error::Result;
use crate::scene::{Scene, SceneView, Suite, generate::generate};
use crate::sim::mujoco::{Data, Model, ObjectKind};
use crate::sim::trial::{Outcome, TrialConfig, run_trial};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Everything an evaluation run is configured by.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalConfig {
    /// Which detector runs: the paper's (its `detector` config) or the
    /// Pas & Platt baseline (its `pas_platt` config). (default: edge)
    pub method: DetectorKind,
    pub detector: DetectorConfig,
    pub pas_platt: PasPlattConfig,
    pub trial: TrialConfig,
    /// Friction coefficient of the antipodal test. (default: 0.5)
    pub mu: f64,
    /// Safety cap on hypotheses executed per frame; hitting it is logged. (default: 300)
    pub max_candidates: usize,
    /// Which physics engine executes the trials. (default: mujoco)
    pub engine: Engine,
    /// The detector when `method` is external (from the command line, never a file).
    #[serde(skip_deserializing, skip_serializing_if = "Option::is_none")]
    pub external: Option<crate::external::External>,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            method: DetectorKind::Edge,
            detector: DetectorConfig::default(),
            pas_platt: PasPlattConfig::default(),
            trial: TrialConfig::default(),
            mu: 0.5,
            max_candidates: 300,
            engine: Engine::Mujoco,
            external: None,
        }
    }
}

impl EvalConfig {
    /// The name rows carry in their `detector` column.
    pub fn detector_name(&self) -> &str {
        super::summary::detector_label(self.method, self.external_name())
    }

    /// An external detector's `--detector-name`.
    pub fn external_name(&self) -> Option<&str> {
        self.external.as_ref().map(|e| e.name.as_str())
    }

    /// sha256 of the running detector's configuration (JSON).
    pub fn detector_config_sha256(&self) -> String {
        // An external detector's is of its command line (or grasps file) and name.
        let json = match self.method {
            DetectorKind::Edge => serde_json::to_vec(&self.detector),
            DetectorKind::PasPlatt => serde_json::to_vec(&self.pas_platt),
            DetectorKind::External => serde_json::to_vec(&self.external),
        }
        .expect("configurations serialise");
        crate::files::sha256_hex(&json)
    }
}

/// What one scene gave: its record, and pictures for a person to look at.
#[derive(Clone, Debug)]
pub struct SceneResult {
    pub record: SceneRecord,
    /// The per-frame cap was hit.
    pub capped: bool,
    /// (file name, PNG), first scenes only.
    pub pictures: Vec<(String, Vec<u8>)>,
}

/// How many scenes of a run keep their colour image and detection overlay.
pub const PICTURED_SCENES: usize = 4;

/// Generates, renders, detects, labels and executes one scene.
pub fn evaluate_scene(suite: &Suite, index: usize, config: &EvalConfig) -> Result<SceneResult> {
    evaluate_scene_in(suite, index, config, &mut None)
}

/// [`evaluate_scene`], rendering in the GL context `gl` holds (a worker's,
/// kept from scene to scene).
pub fn evaluate_scene_in(
    suite: &Suite,
    index: usize,
    config: &EvalConfig,
    gl: &mut Option<crate::sim::mujoco::OffscreenContext>,
) -> Result<SceneResult> {
    let scene = generate(suite, index)?;
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let model = crate::sim::trial::trial_model(&scene.mjcf(), &config.trial)?;
    let compile_ms = ms(t);
    // One state for the render and every trial: each trial resets it to the
    // settled scene (as a fresh one would be: mj_makeData resets the same
    // way), instead of one allocated for the render and one for the trials.
    let mut data = Data::new(&model)?;
    let t = Instant::now();
    let clean = scene.render_clean_in(&mut data, gl)?;
    let render_ms = ms(t);
    let t = Instant::now();
    let view = scene.sensed(clean, 0);
    let noise_ms = ms(t);
    let t = Instant::now();
    let Detection {
        candidates: all,
        overlay,
        error: detector_error,
    } = detect(config, &scene.gripper, &view.noisy, index as u64);
    let detect_ms = ms(t);
    let pictures = if index < PICTURED_SCENES {
        let color = crate::sensor::canvas::Canvas::from_frame(&view.noisy).png()?;
        vec![
            (format!("scene_{index}_color.png"), color),
            (format!("scene_{index}_overlay.png"), overlay.png()?),
        ]
    } else {
        Vec::new()
    };
    let mut candidates: Vec<&Candidate> = all.iter().collect();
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
    let (mut trial_wall_ms, mut rapier_trial_wall_ms) = (Vec::new(), Vec::new());
    for c in candidates {
        let t = Instant::now();
        data.reset();
        let (row, _, rapier_ms) = execute_in(&scene, &view, c, config, &mut data)?;
        rows.push(row);
        trial_wall_ms.push(t.elapsed().as_secs_f64() * 1e3 - rapier_ms.unwrap_or(0.0));
        rapier_trial_wall_ms.extend(rapier_ms);
    }
    let rapier_drift_m = (config.engine != Engine::Mujoco)
        .then(|| crate::sim::rapier::hold_still(&scene.rapier_world(), &scene.gripper, 1.0));
    Ok(SceneResult {
        record: SceneRecord {
            index,
            single: suite
                .group_of(index)
                .is_some_and(|(g, _)| g.mode == crate::scene::Mode::Single),
            objects: scene.objects.iter().map(|o| o.def.name.clone()).collect(),
            rows,
            compile_ms,
            render_ms,
            noise_ms,
            detect_ms,
            trial_wall_ms,
            rapier_trial_wall_ms,
            rapier_drift_m,
            detector_error,
        },
        capped,
        pictures,
    })
}

/// What the configured detector gave on one frame.
pub struct Detection {
    /// Every candidate, handles by rank first.
    pub candidates: Vec<Candidate>,
    /// The frame with what it found drawn on it.
    pub overlay: crate::sensor::canvas::Canvas,
    /// Why an external detector gave nothing for this frame (it counts as a failed pick).
    pub error: Option<String>,
}

/// The configured detector on frame `number` (the scene's index in `eval`:
/// what an external detector's request and an offline grasps file name).
pub fn detect(
    config: &EvalConfig,
    hand: &crate::gripper::GripperModel,
    frame: &crate::sensor::Frame,
    number: u64,
) -> Detection {
    let (candidates, overlay, error) = match config.method {
        DetectorKind::Edge => {
            let d = Detector::new(config.detector.clone(), hand.clone()).detect(frame);
            let overlay = crate::detector::overlay::overlay(frame, &d);
            (d.candidates, overlay, None)
        }
        DetectorKind::PasPlatt => {
            let d = PasPlatt::new(config.pas_platt.clone(), hand.clone()).detect(frame);
            let overlay = crate::baselines::pas_platt::overlay(frame, &d);
            (d.candidates, overlay, None)
        }
        DetectorKind::External => {
            let external = config
                .external
                .as_ref()
                .expect("an external run is configured with its detector");
            let (candidates, error) = match external.grasps(number, frame, hand) {
                Ok(grasps) => (
                    crate::external::candidates(&grasps, &frame.intrinsics, hand),
                    None,
                ),
                Err(e) => (Vec::new(), Some(e)),
            };
            let mut overlay = crate::sensor::canvas::Canvas::from_frame(frame);
            crate::detector::overlay::closing_axes(
                &mut overlay,
                &frame.intrinsics,
                candidates.iter().filter(|c| c.rank.is_some()),
            );
            (candidates, overlay, error)
        }
    };
    Detection {
        candidates,
        overlay,
        error,
    }
}

/// A hypothesis as the world-frame grasp, and the body it is aimed at.
pub fn grasp_and_target(
    scene: &Scene,
    view: &SceneView,
    model: &Model,
    c: &Candidate,
) -> (crate::sim::trial::Grasp, String) {
    let world_from_camera = view
        .clean
        .frame
        .world_from_camera
        .expect("rendered frames know their pose");
    (
        grasp_from_handle(c, &world_from_camera, &scene.gripper),
        target_body(view, model, c),
    )
}

/// The body under a hypothesis's centre pixel in the true segmentation
/// ("world" for the table and the background).
fn target_body(view: &SceneView, model: &Model, c: &Candidate) -> String {
    let frame = &view.clean.frame;
    let (w, h) = (frame.width() as i64, frame.height() as i64);
    let (u, v) = (c.pixel[0].round() as i64, c.pixel[1].round() as i64);
    let body = if (0..w).contains(&u) && (0..h).contains(&v) {
        view.clean.segmentation[(v * w + u) as usize] as usize
    } else {
        0
    };
    if body == 0 {
        "world".to_string()
    } else {
        model.name(ObjectKind::Body, body).unwrap_or_default()
    }
}

/// Labels one hypothesis and executes it in the configured engine(s), in
/// MuJoCo on `data` (a state of the scene's model, left where the trial
/// ends): its row, the trial that decides `outcome` (MuJoCo's unless the
/// engine is rapier alone), and the rapier trial's wall time (ms) when
/// rapier ran beside MuJoCo.
pub fn execute_in(
    scene: &Scene,
    view: &SceneView,
    c: &Candidate,
    config: &EvalConfig,
    data: &mut Data<'_>,
) -> Result<(CandidateRow, crate::sim::trial::TrialResult, Option<f64>)> {
    let model = data.model();
    let (grasp, target) = grasp_and_target(scene, view, model, c);
    let object = scene
        .objects
        .iter()
        .find(|o| o.body == target)
        .map_or("table".into(), |o| o.def.name.clone());
    let lab = label(scene, &grasp, config.mu);
    let rapier = || {
        crate::sim::rapier::run_trial(
            &scene.rapier_world(),
            &scene.gripper,
            &grasp,
            &target,
            &config.trial,
        )
        .map(|(trial, _)| trial)
    };
    let (trial, beside, rapier_ms) = match config.engine {
        Engine::Mujoco => (
            run_trial(data, &scene.gripper, &grasp, &target, &config.trial)?,
            None,
            None,
        ),
        Engine::Rapier => (rapier()?, None, None),
        Engine::Both => {
            let mujoco = run_trial(data, &scene.gripper, &grasp, &target, &config.trial)?;
            let t = Instant::now();
            let r = rapier()?;
            (
                mujoco,
                Some(r.outcome),
                Some(t.elapsed().as_secs_f64() * 1e3),
            )
        }
    };
    let f = c.features.as_ref();
    let row = CandidateRow {
        scene: scene.index,
        object,
        candidate: c.id,
        stage: c.stage,
        pass_parallel: c.pass_parallel.into(),
        pass_occlusion: c.pass_occlusion.into(),
        rank: c.rank,
        duplicate_of: c.duplicate_of,
        segment: c.segment,
        centre_offset: c.centre_offset,
        cost: c.cost,
        a_b: f.map(|f| f.a_b),
        a_axis: f.map(|f| f.a_axis),
        center_x: c.center[0],
        center_y: c.center[1],
        c_z: c.center[2],
        closing_x: c.closing[0],
        closing_y: c.closing[1],
        closing_z: c.closing[2],
        width: c.width,
        grasp_depth: c.grasp_depth,
        approach_down: -grasp.approach[2],
        label: lab.label.into(),
        label_reason: lab.failure.map_or("", |f| f.as_str()).to_string(),
        collision_with: lab.collided.as_ref().map_or(String::new(), |c| {
            let what = match &c.body {
                None => "table",
                Some(b) if *b == target => "target",
                Some(_) => "other",
            };
            format!("{}:{what}", c.part)
        }),
        collision_depth: lab.collided.as_ref().map(|c| c.depth),
        outcome: trial.outcome,
        success: u8::from(trial.outcome == Outcome::Success),
        trial_ms: (trial.simulated_s * 1e3).round(),
        detector: config.detector_name().to_string(),
        outcome_rapier: beside,
        success_rapier: beside.map(|o| u8::from(o == Outcome::Success)),
    };
    Ok((row, trial, rapier_ms))
}

/// A finished evaluation: the summary and the files of the run folder
/// (path inside the folder, bytes).
pub struct Evaluation {
    pub summary: Summary,
    pub files: Vec<(String, Vec<u8>)>,
}

/// A progress bar over `len` items of `unit`, labelled `message`.
pub fn progress_bar(len: usize, unit: &str, message: String) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit}, {{elapsed}} elapsed, ETA {{eta}}"
        ))
        .expect("a valid template"),
    );
    bar.set_message(message);
    bar
}

/// One shard of a run: the scenes whose index is `index` modulo `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// `K/N`, or `auto/N` with K from `SLURM_ARRAY_TASK_ID` or
    /// `JOB_COMPLETION_INDEX` (Slurm job arrays, Kubernetes Indexed Jobs).
    pub fn parse(text: &str) -> std::result::Result<Shard, String> {
        let bad = || format!("--shard must be K/N or auto/N with 0 <= K < N, got '{text}'");
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        let index: usize = if k.trim() == "auto" {
            let var = ["SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX"]
                .iter()
                .find_map(|v| std::env::var(v).ok())
                .ok_or("--shard auto/N needs SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX set")?;
            var.trim().parse().map_err(|_| {
                format!("--shard auto: the task index '{var}' is not a whole number")
            })?
        } else {
            k.trim().parse().map_err(|_| bad())?
        };
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    pub fn holds(&self, scene: usize) -> bool {
        scene % self.count == self.index
    }
}

/// What a run's files are computed from: what ran, and every scene's record.
pub struct RunRecords {
    pub suite: String,
    pub suite_sha256: String,
    pub detector: DetectorKind,
    pub detector_config_sha256: String,
    /// An external detector's name.
    pub detector_name: Option<String>,
    pub engine: Engine,
    /// MuJoCo's time step in the trials (s).
    pub trial_timestep_s: f64,
    pub shard: Option<Shard>,
    /// By scene index.
    pub records: Vec<SceneRecord>,
    pub crashed: Vec<Crash>,
    /// (file name, PNG) of the pictured scenes.
    pub pictures: Vec<(String, Vec<u8>)>,
}

/// Evaluates every scene of a suite (of `shard`, when given) in parallel on
/// rayon's pool (each worker builds its own MuJoCo model and data per scene,
/// and keeps one GL context from scene to scene), with a progress bar, and
/// returns the files of the run folder ([`run_files`]).
pub fn evaluate(suite: &Suite, config: &EvalConfig) -> Result<Evaluation> {
    evaluate_shard(suite, config, None)
}

/// [`evaluate`] of one shard's scenes.
pub fn evaluate_shard(
    suite: &Suite,
    config: &EvalConfig,
    shard: Option<Shard>,
) -> Result<Evaluation> {
    evaluate_resumable(
        suite,
        config,
        shard,
        None,
        std::collections::BTreeMap::new(),
    )
}

/// [`evaluate_shard`], keeping each finished scene in `checkpoint` and
/// taking the scenes in `done` (a resumed run's) as they are.
pub fn evaluate_resumable(
    suite: &Suite,
    config: &EvalConfig,
    shard: Option<Shard>,
    checkpoint: Option<&super::checkpoint::Checkpoint>,
    mut done: std::collections::BTreeMap<usize, SceneResult>,
) -> Result<Evaluation> {
    use rayon::prelude::*;
    let indices: Vec<usize> = (0..suite.len())
        .filter(|&i| shard.is_none_or(|s| s.holds(i)) && !done.contains_key(&i))
        .collect();
    let finished = std::sync::atomic::AtomicUsize::new(0);
    let bar = progress_bar(indices.len(), "scenes", format!("eval {}", suite.name));
    let outcomes: Vec<(usize, Result<SceneResult>)> = indices
        .into_par_iter()
        .map_init(
            || None,
            |gl, i| {
                let r = evaluate_scene_in(suite, i, config, gl).and_then(|s| {
                    if let Some(c) = checkpoint {
                        let n = finished.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
                        c.save(&s, n)?;
                    }
                    Ok(s)
                });
                bar.inc(1);
                (i, r)
            },
        )
        .collect();
    bar.finish_and_clear();
    let mut results: Vec<SceneResult> = std::mem::take(&mut done).into_values().collect();
    let mut crashed = Vec::new();
    for (scene, r) in outcomes {
        match r {
            Ok(s) => results.push(s),
            Err(e) => crashed.push(Crash {
                scene,
                kind: e.kind().to_string(),
                message: e.to_string(),
            }),
        }
    }
    results.sort_by_key(|s| s.record.index);
    let mut pictures = Vec::new();
    let mut records = Vec::new();
    for s in results {
        pictures.extend(s.pictures);
        records.push(s.record);
    }
    run_files(RunRecords {
        suite: suite.name.clone(),
        suite_sha256: suite.sha256.clone(),
        detector: config.method,
        detector_config_sha256: config.detector_config_sha256(),
        detector_name: config.external_name().map(str::to_string),
        engine: config.engine,
        trial_timestep_s: config.trial.timestep,
        shard,
        records,
        crashed,
        pictures,
    })
}

/// The files of a run folder: `candidates.csv`, `summary.json`,
/// `report.md`, `plots/stages.png`, `plots/outcomes.png`,
/// `plots/depth_width.png` and `scenes/scene_N_{color,overlay}.png` of the
/// first scenes; a shard's also `scenes.jsonl`, every scene's record (what
/// `merge` puts together).
pub fn run_files(run: RunRecords) -> Result<Evaluation> {
    let records = run.records;
    let all_rows: Vec<CandidateRow> = records
        .iter()
        .flat_map(|s| s.rows.iter().cloned())
        .collect();
    let csv = crate::files::csv_rows(&all_rows)?;
    let mut summary =
        super::summary::summarize_as(&run.suite, &run.suite_sha256, &records, run.crashed);
    summary.detector = run.detector;
    summary.detector_config_sha256 = run.detector_config_sha256;
    summary.detector_name = run.detector_name;
    summary.engine = run.engine;
    summary.trial_timestep_s = run.trial_timestep_s;
    summary.shard = run.shard;
    let json = crate::files::json_file(&summary);
    let mut files = vec![
        ("candidates.csv".to_string(), csv),
        ("summary.json".to_string(), json),
        (
            "report.md".to_string(),
            (super::report::report_md(&summary)
                + &super::report::failure_breakdown(&all_rows)
                + &summary
                    .engines
                    .as_ref()
                    .map_or(String::new(), |e| super::engines::report_md(e, &all_rows)))
                .into_bytes(),
        ),
        (
            "plots/stages.png".to_string(),
            super::plots::stages_plot(&all_rows)?,
        ),
        (
            "plots/outcomes.png".to_string(),
            super::plots::outcomes_plot(&all_rows)?,
        ),
        (
            "plots/depth_width.png".to_string(),
            super::plots::depth_width_plot(&all_rows)?,
        ),
    ];
    if run.shard.is_some() {
        files.push((
            SCENE_RECORDS.to_string(),
            crate::files::json_lines(&records),
        ));
    }
    files.extend(
        run.pictures
            .into_iter()
            .map(|(n, png)| (format!("scenes/{n}"), png)),
    );
    Ok(Evaluation { summary, files })
}

/// A shard's per-scene records, one JSON object a line.
pub const SCENE_RECORDS: &str = "scenes.jsonl";
