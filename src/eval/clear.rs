//! `edgegrasp clear`: the clutter-removal protocol of VGN (Breyer et al.,
//! CoRL 2020) and GIGA (Jiang et al., RSS 2021). Each scene of a suite is a
//! round: sense, detect, execute the top-ranked handle in the world as the
//! last attempt left it, take out what came up, let the rest settle, sense
//! again. A round ends when the table is clear, the detector proposes no
//! handle, after `max_consecutive_failures` failed attempts in a row (VGN's
//! rule: 2), or at `max_attempts`.
//!
//! - GSR, the grasp success rate: attempts whose trial succeeded (the
//!   target came up held between both fingers) over attempts.
//! - DR, the declutter rate: objects taken out by grasps over objects
//!   placed, pooled over rounds (VGN's `percent_cleared`). Objects within a
//!   round are not independent draws, so its Wilson interval is optimistic.
//!
//! The world carries over as poses. After a trial (its lift and hold end
//! 1.5 s after the close) every object keeps the pose the physics left it
//! in; the next world starts from those poses at rest, the hand parked, and
//! settles as a generated scene does. An object that came up (rose at least
//! `success_rise` and stayed up through the hold) is taken out of the world
//! and counts as removed, whether it was the target or came up with it;
//! objects that left the table are taken out and count as not cleared.
//! Every frame of a round draws its sensor noise afresh from the scene seed
//! and the attempt number (the first frame is `eval`'s), so a round is a
//! pure function of the suite, the scene index and the configuration.

use super::metrics::{Rate, wilson};
use super::run::{EvalConfig, Shard, detect, execute_in};
use super::summary::{Crash, Spread, spread};
use crate::baselines::DetectorKind;
use crate::error::{Error, Result};
use crate::scene::generate::{generate, resettle};
use crate::scene::{Scene, SceneObject, Suite};
use crate::sensor::canvas::Canvas;
use crate::sim::mujoco::{Data, ObjectKind};
use crate::sim::trial::Outcome;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::time::Instant;

/// When a round stops.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClearRules {
    /// A round ends after this many failed attempts in a row. (VGN: 2)
    pub max_consecutive_failures: usize,
    /// Hard cap on attempts per round (three per object of VGN's 5-object
    /// rounds). (default: 15)
    pub max_attempts: usize,
}

impl Default for ClearRules {
    fn default() -> Self {
        ClearRules {
            max_consecutive_failures: 2,
            max_attempts: 15,
        }
    }
}

/// An external detector's frame number is the round's index times this plus the attempt.
pub const FRAMES_PER_ROUND: usize = 1000;

/// Why a round ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RoundEnd {
    TableClear,
    NoHandle,
    ConsecutiveFailures,
    AttemptCap,
}

impl RoundEnd {
    pub fn as_str(self) -> &'static str {
        match self {
            RoundEnd::TableClear => "table_clear",
            RoundEnd::NoHandle => "no_handle",
            RoundEnd::ConsecutiveFailures => "consecutive_failures",
            RoundEnd::AttemptCap => "attempt_cap",
        }
    }
}

/// One attempt: a row of `rounds.csv`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AttemptRow {
    /// The scene index.
    pub round: usize,
    /// 0 for the first attempt of the round.
    pub attempt: usize,
    /// Objects on the table when the frame was taken.
    pub objects_left: usize,
    /// The executed handle: its candidate id in that frame, its cost (edge
    /// detector), centre c (camera frame, m), closing axis, width, grasp
    /// depth and cos of the approach against straight down.
    pub candidate: usize,
    pub cost: Option<f64>,
    pub center_x: f64,
    pub center_y: f64,
    pub c_z: f64,
    pub closing_x: f64,
    pub closing_y: f64,
    pub closing_z: f64,
    pub width: f64,
    pub grasp_depth: f64,
    pub approach_down: f64,
    /// The object under the handle's centre ("table" when none).
    pub object: String,
    pub label: u8,
    pub label_reason: String,
    pub outcome: Outcome,
    pub success: u8,
    /// Objects the attempt took out of the world (';' between names).
    pub removed: String,
    /// Objects that left the table during the attempt and settling.
    pub left_table: String,
    /// Simulated duration of the trial (ms).
    pub trial_ms: f64,
    /// The detector's name (as candidates.csv's `detector`).
    pub detector: String,
}

/// One finished round (a shard keeps them in `rounds.jsonl`; the worlds
/// and frames stay in memory).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Round {
    pub index: usize,
    /// Objects on the table at the start.
    pub placed: usize,
    /// Objects taken out by grasps.
    pub cleared: usize,
    /// Objects that left the table.
    pub lost: usize,
    pub attempts: Vec<AttemptRow>,
    pub end: RoundEnd,
    /// The world before each attempt, and after the last.
    #[serde(skip)]
    pub worlds: Vec<Scene>,
    /// Each frame seen before an attempt with the executed handle drawn on
    /// it (when pictures were asked for).
    #[serde(skip)]
    pub frames: Vec<Canvas>,
    pub wall_ms: f64,
    pub detect_ms: Vec<f64>,
}

/// The objects' names, ';' between them.
fn names<'a>(objects: impl Iterator<Item = &'a SceneObject>) -> String {
    objects
        .map(|o| o.def.name.as_str())
        .collect::<Vec<_>>()
        .join(";")
}

/// The world after an attempt, and what left it.
pub struct CarriedOver {
    /// The objects still on the table, settled, as the next frame sees them.
    pub world: Scene,
    /// Objects that came up (taken out of the world, cleared).
    pub up: Vec<SceneObject>,
    /// Names of the objects that left the table (taken out, not cleared).
    pub fell: Vec<String>,
}

/// The world after a trial on `data` (a state of `world`'s model, where the
/// trial left it): the bodies in `lifted` taken out, every other object at
/// the pose the physics left it in, settled from rest with the hand parked.
pub fn carry_over(world: &Scene, data: &Data<'_>, lifted: &[String]) -> Result<CarriedOver> {
    let model = data.model();
    let (up, stay): (Vec<SceneObject>, Vec<SceneObject>) = world
        .objects
        .iter()
        .cloned()
        .partition(|o| lifted.contains(&o.body));
    let mut after = Vec::new();
    for o in stay {
        let b = model
            .id(ObjectKind::Body, &o.body)
            .ok_or_else(|| Error::Usage(format!("the trial's model has no body '{}'", o.body)))?;
        after.push(SceneObject {
            pos: data.body_pos(b),
            quat: data.body_quat(b),
            ..o
        });
    }
    let mut fell = Vec::new();
    let (objects, settle) = resettle(world, after, &mut fell)?;
    let mut next = world.clone();
    next.objects = objects;
    next.settle = settle;
    next.removed.extend(fell.iter().cloned());
    Ok(CarriedOver {
        world: next,
        up,
        fell,
    })
}

/// Runs one round from `scene` (its objects settled), drawing frames when
/// `pictures`. The world carries over from MuJoCo's state, so MuJoCo runs
/// the trials whatever `config.engine` says.
pub fn run_round(
    scene: Scene,
    config: &EvalConfig,
    rules: &ClearRules,
    pictures: bool,
) -> Result<Round> {
    let config = &EvalConfig {
        engine: super::engines::Engine::Mujoco,
        ..config.clone()
    };
    let start = Instant::now();
    let (index, placed) = (scene.index, scene.objects.len());
    let mut world = scene;
    let mut worlds = vec![world.clone()];
    let (mut attempts, mut frames, mut detect_ms) = (Vec::new(), Vec::new(), Vec::new());
    let (mut cleared, mut lost, mut failures) = (0, 0, 0);
    let end = loop {
        if world.objects.is_empty() {
            break RoundEnd::TableClear;
        }
        if failures >= rules.max_consecutive_failures {
            break RoundEnd::ConsecutiveFailures;
        }
        if attempts.len() >= rules.max_attempts {
            break RoundEnd::AttemptCap;
        }
        let (k, left) = (attempts.len(), world.objects.len());
        let model = crate::sim::trial::trial_model(&world.mjcf(), &config.trial)?;
        let view = world.render_with(&model, k as u64)?;
        let t = Instant::now();
        // Frame numbers name the round and the attempt: 1000 per round.
        let number = (index * FRAMES_PER_ROUND + k) as u64;
        let detection = detect(config, &world.gripper, &view.noisy, number);
        if let Some(e) = &detection.error {
            eprintln!("edgegrasp: round {index}, attempt {k}: the detector gave nothing: {e}");
        }
        let candidates = detection.candidates;
        detect_ms.push(t.elapsed().as_secs_f64() * 1e3);
        let Some(top) = candidates.iter().find(|c| c.rank == Some(1)) else {
            break RoundEnd::NoHandle;
        };
        if pictures {
            let mut canvas = Canvas::from_frame(&view.noisy);
            crate::detector::overlay::closing_axes(
                &mut canvas,
                &view.noisy.intrinsics,
                std::iter::once(top),
            );
            frames.push(canvas);
        }
        let mut data = Data::new(&model)?;
        let (row, trial, _) = execute_in(&world, &view, top, config, &mut data)?;
        let next = carry_over(&world, &data, &trial.lifted)?;
        let (up, fell) = (next.up, next.fell);
        world = next.world;
        cleared += up.len();
        lost += fell.len();
        let success = row.outcome == Outcome::Success;
        failures = if success { 0 } else { failures + 1 };
        attempts.push(AttemptRow {
            round: index,
            attempt: k,
            objects_left: left,
            candidate: row.candidate,
            cost: row.cost,
            center_x: row.center_x,
            center_y: row.center_y,
            c_z: row.c_z,
            closing_x: row.closing_x,
            closing_y: row.closing_y,
            closing_z: row.closing_z,
            width: row.width,
            grasp_depth: row.grasp_depth,
            approach_down: row.approach_down,
            object: row.object,
            label: row.label,
            label_reason: row.label_reason,
            outcome: row.outcome,
            success: row.success,
            removed: names(up.iter()),
            left_table: fell.join(";"),
            trial_ms: row.trial_ms,
            detector: row.detector,
        });
        worlds.push(world.clone());
    };
    Ok(Round {
        index,
        placed,
        cleared,
        lost,
        attempts,
        end,
        worlds,
        frames,
        wall_ms: start.elapsed().as_secs_f64() * 1e3,
        detect_ms,
    })
}

/// `summary.json` of a clutter-removal run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClearSummary {
    pub suite: String,
    /// sha256 of the suite file's text: the rounds this run played.
    pub suite_sha256: String,
    pub version: String,
    pub detector: DetectorKind,
    pub detector_config_sha256: String,
    /// An external detector's `--detector-name`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detector_name: Option<String>,
    pub rules: ClearRules,
    /// Set on a shard's run (`clear --shard K/N`): which rounds it holds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
    pub rounds: usize,
    pub objects_placed: usize,
    /// Taken out by grasps.
    pub objects_cleared: usize,
    /// Left the table.
    pub objects_lost: usize,
    pub attempts: usize,
    /// Grasp success rate: successful attempts / attempts.
    pub gsr: Rate,
    /// Declutter rate: objects cleared / objects placed.
    pub dr: Rate,
    /// Mean attempts per round.
    pub attempts_per_round: f64,
    /// How many rounds ended for each reason.
    pub ended: BTreeMap<String, usize>,
    /// Rounds that failed to run, with why.
    pub crashed: Vec<Crash>,
    /// round: wall time of a round; detect: of a detection.
    pub timing_ms: BTreeMap<String, Spread>,
    /// GSR and DR round by round, for the nightly gate's paired test
    /// (absent from summaries written before it existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub per_round: Option<crate::eval::summary::PerScene>,
}

/// The summary of finished rounds.
pub fn summarize(
    suite: &Suite,
    config: &EvalConfig,
    rules: &ClearRules,
    rounds: &[Round],
    crashed: Vec<Crash>,
) -> ClearSummary {
    summarize_as(&ClearMeta::of(suite, config, rules), rounds, crashed)
}

/// What a clutter-removal run played: its suite, detector and rules.
#[derive(Clone, Debug, PartialEq)]
pub struct ClearMeta {
    pub suite: String,
    pub suite_sha256: String,
    pub detector: DetectorKind,
    pub detector_config_sha256: String,
    pub detector_name: Option<String>,
    pub rules: ClearRules,
}

impl ClearMeta {
    pub fn of(suite: &Suite, config: &EvalConfig, rules: &ClearRules) -> ClearMeta {
        ClearMeta {
            suite: suite.name.clone(),
            suite_sha256: suite.sha256.clone(),
            detector: config.method,
            detector_config_sha256: config.detector_config_sha256(),
            detector_name: config.external_name().map(str::to_string),
            rules: rules.clone(),
        }
    }
}

/// [`summarize`] for the run `meta` describes.
pub fn summarize_as(meta: &ClearMeta, rounds: &[Round], crashed: Vec<Crash>) -> ClearSummary {
    let attempts: Vec<&AttemptRow> = rounds.iter().flat_map(|r| &r.attempts).collect();
    let placed: usize = rounds.iter().map(|r| r.placed).sum();
    let cleared: usize = rounds.iter().map(|r| r.cleared).sum();
    let mut ended = BTreeMap::new();
    for r in rounds {
        *ended.entry(r.end.as_str().to_string()).or_insert(0) += 1;
    }
    let mut timing_ms = BTreeMap::new();
    timing_ms.insert(
        "round".to_string(),
        spread(rounds.iter().map(|r| r.wall_ms).collect()),
    );
    timing_ms.insert(
        "detect".to_string(),
        spread(rounds.iter().flat_map(|r| r.detect_ms.clone()).collect()),
    );
    ClearSummary {
        suite: meta.suite.clone(),
        suite_sha256: meta.suite_sha256.clone(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        detector: meta.detector,
        detector_config_sha256: meta.detector_config_sha256.clone(),
        detector_name: meta.detector_name.clone(),
        rules: meta.rules.clone(),
        shard: None,
        rounds: rounds.len(),
        objects_placed: placed,
        objects_cleared: cleared,
        objects_lost: rounds.iter().map(|r| r.lost).sum(),
        attempts: attempts.len(),
        gsr: wilson(
            attempts.iter().filter(|a| a.success == 1).count() as u64,
            attempts.len() as u64,
        ),
        dr: wilson(cleared as u64, placed as u64),
        attempts_per_round: attempts.len() as f64 / rounds.len().max(1) as f64,
        ended,
        crashed,
        timing_ms,
        per_round: (!rounds.is_empty()).then(|| per_round(rounds)),
    }
}

/// Each round's successful attempts of its attempts (`clear.gsr`) and
/// objects cleared of those placed (`clear.dr`).
fn per_round(rounds: &[Round]) -> crate::eval::summary::PerScene {
    let gsr = rounds
        .iter()
        .map(|r| {
            let won = r.attempts.iter().filter(|a| a.success == 1).count();
            [won as u64, r.attempts.len() as u64]
        })
        .collect();
    let dr = rounds
        .iter()
        .map(|r| [r.cleared as u64, r.placed as u64])
        .collect();
    crate::eval::summary::PerScene {
        scenes: rounds.iter().map(|r| r.index).collect(),
        counts: BTreeMap::from([("clear.gsr".to_string(), gsr), ("clear.dr".to_string(), dr)]),
    }
}

/// GIGA's Table I (Jiang et al., RSS 2021), GSR / DR in %: (method, packed, pile).
const PUBLISHED: [(&str, [f64; 2], [f64; 2]); 3] = [
    ("GPD", [35.4, 30.7], [17.7, 9.2]),
    ("VGN", [74.5, 79.2], [60.7, 44.0]),
    ("GIGA", [83.5, 84.3], [69.3, 49.8]),
];

/// `report.md` of a clutter-removal run.
pub fn report_md(s: &ClearSummary) -> String {
    let mut md = format!(
        "# edgegrasp clear: `{}`, detector {}\n\n\
         {} rounds, {} objects placed, {} attempts ({:.2} a round); a round ends when the table is clear, \
         the detector proposes no handle, after {} failed attempts in a row, or at {} attempts.\n\n\
         | | GSR (successful grasps / attempts) | DR (objects cleared / placed) |\n|---|---|---|\n\
         | this run | {} | {} |\n",
        s.suite,
        super::summary::detector_label(s.detector, s.detector_name.as_deref()),
        s.rounds,
        s.objects_placed,
        s.attempts,
        s.attempts_per_round,
        s.rules.max_consecutive_failures,
        s.rules.max_attempts,
        s.gsr,
        s.dr
    );
    for (method, packed, pile) in PUBLISHED {
        md.push_str(&format!(
            "| {method} (GIGA's Table I: packed / pile) | {:.1} / {:.1} % | {:.1} / {:.1} % |\n",
            packed[0], pile[0], packed[1], pile[1]
        ));
    }
    md.push_str(
        "\nThe published figures are context, not a like-for-like comparison: their objects, \
         simulator (PyBullet), gripper, camera (a fused TSDF of several views for VGN and GIGA) and \
         success rule differ from these.\n\n## How rounds ended\n\n| reason | rounds |\n|---|---|\n",
    );
    for (reason, n) in &s.ended {
        md.push_str(&format!("| {reason} | {n} |\n"));
    }
    md.push_str(&format!(
        "\n{} objects left the table (not cleared). Wall time per round: median {:.0} ms, p95 {:.0} ms.\n",
        s.objects_lost,
        s.timing_ms.get("round").map_or(0.0, |t| t.median),
        s.timing_ms.get("round").map_or(0.0, |t| t.p95),
    ));
    for c in &s.crashed {
        md.push_str(&format!("\ncrashed: {c}\n"));
    }
    md
}

/// How many rounds of a run keep their strip of frames.
pub const PICTURED_ROUNDS: usize = 4;

/// A finished clutter-removal run: the summary and the files of its folder.
pub struct Clearing {
    pub summary: ClearSummary,
    pub files: Vec<(String, Vec<u8>)>,
}

/// Plays every round of a suite (of `shard`, when given) in parallel on
/// rayon's pool, with a progress bar.
pub fn clear(
    suite: &Suite,
    config: &EvalConfig,
    rules: &ClearRules,
    shard: Option<Shard>,
) -> Result<Clearing> {
    use rayon::prelude::*;
    let indices: Vec<usize> = (0..suite.len())
        .filter(|&i| shard.is_none_or(|s| s.holds(i)))
        .collect();
    let bar = super::run::progress_bar(indices.len(), "rounds", format!("clear {}", suite.name));
    let outcomes: Vec<(usize, Result<Round>)> = indices
        .into_par_iter()
        .map(|i| {
            let r = generate(suite, i)
                .and_then(|scene| run_round(scene, config, rules, i < PICTURED_ROUNDS));
            bar.inc(1);
            (i, r)
        })
        .collect();
    bar.finish_and_clear();
    let (mut rounds, mut crashed) = (Vec::new(), Vec::new());
    for (scene, r) in outcomes {
        match r {
            Ok(round) => rounds.push(round),
            Err(e) => crashed.push(Crash {
                scene,
                kind: e.kind().to_string(),
                message: e.to_string(),
            }),
        }
    }
    let mut strips = Vec::new();
    for r in rounds.iter_mut().filter(|r| !r.frames.is_empty()) {
        let numbered: Vec<(usize, Canvas)> = std::mem::take(&mut r.frames)
            .into_iter()
            .enumerate()
            .collect();
        let strip = crate::scene::preview::contact_sheet(&numbered, numbered.len().min(5), 2);
        strips.push((format!("round_{}.png", r.index), strip.png()?));
    }
    clear_files(
        &ClearMeta::of(suite, config, rules),
        shard,
        rounds,
        crashed,
        strips,
    )
}

/// A shard's per-round records, one JSON object a line.
pub const ROUND_RECORDS: &str = "rounds.jsonl";

/// The files of a clutter-removal run: `rounds.csv`, `summary.json`,
/// `report.md`, `rounds/round_N.png` (the `strips`); a shard's also
/// `rounds.jsonl`, what `merge` puts together.
pub fn clear_files(
    meta: &ClearMeta,
    shard: Option<Shard>,
    rounds: Vec<Round>,
    crashed: Vec<Crash>,
    strips: Vec<(String, Vec<u8>)>,
) -> Result<Clearing> {
    let mut summary = summarize_as(meta, &rounds, crashed);
    summary.shard = shard;
    let csv = crate::files::csv_rows(rounds.iter().flat_map(|r| &r.attempts))?;
    let json = crate::files::json_file(&summary);
    let mut files = vec![
        ("rounds.csv".to_string(), csv),
        ("summary.json".to_string(), json),
        ("report.md".to_string(), report_md(&summary).into_bytes()),
    ];
    if shard.is_some() {
        files.push((ROUND_RECORDS.to_string(), crate::files::json_lines(&rounds)));
    }
    files.extend(
        strips
            .into_iter()
            .map(|(n, png)| (format!("rounds/{n}"), png)),
    );
    Ok(Clearing { summary, files })
}
