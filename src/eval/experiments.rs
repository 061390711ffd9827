//! The experiments that need no re-simulation: stage ablations and
//! cost-weight sweeps, computed from `candidates.csv` alone (stages only
//! filter and the cost only orders).

use super::metrics::{Rate, wilson};
use super::summary::CandidateRow;
use crate::detector::cost::RankParams;
use crate::error::{Error, Result};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Reads a run's `candidates.csv`.
pub fn read_candidates(path: &Path) -> Result<Vec<CandidateRow>> {
    let mut reader = csv::Reader::from_path(path)
        .map_err(|e| Error::input(path, format!("cannot read: {e}")))?;
    reader
        .deserialize()
        .enumerate()
        .map(|(i, r)| r.map_err(|e| Error::input(path, format!("row {}: {e}", i + 2))))
        .collect()
}

/// The rows of one frame that survive `keep`, ranked by the detector's own
/// ranking ([`crate::detector::cost::rank`]: c_z normalised over the
/// survivors, the cost resolution and tie rule, near duplicates dropped).
pub fn rank_frame<'a>(
    rows: &[&'a CandidateRow],
    keep: impl Fn(&CandidateRow) -> bool,
    params: &RankParams,
) -> Vec<&'a CandidateRow> {
    let kept: Vec<&CandidateRow> = rows.iter().copied().filter(|r| keep(r)).collect();
    let inputs: Vec<_> = kept.iter().map(|r| r.rank_input()).collect();
    let ranking =
        crate::detector::cost::rank(&inputs, crate::detector::cost::depth_range(&inputs), params);
    ranking.order.iter().map(|&i| kept[i]).collect()
}

fn frames(rows: &[CandidateRow]) -> BTreeMap<usize, Vec<&CandidateRow>> {
    let mut by_scene: BTreeMap<usize, Vec<&CandidateRow>> = BTreeMap::new();
    for r in rows {
        by_scene.entry(r.scene).or_default().push(r);
    }
    by_scene
}

/// success@k pooled over frames: the top k survivors of each frame; with
/// k = 1 every one of the run's `frames` counts, and a frame without a
/// survivor (or without any row) is a failure (the robot has nothing to execute).
fn success_at<'a>(
    rows: &'a [CandidateRow],
    frame_count: usize,
    rank: impl Fn(&[&'a CandidateRow]) -> Vec<&'a CandidateRow>,
    k: usize,
) -> Rate {
    let (mut hits, mut tries) = (0u64, 0u64);
    let frames = frames(rows);
    if k == 1 {
        tries += frame_count.saturating_sub(frames.len()) as u64;
    }
    for frame in frames.values() {
        let ranked = rank(frame);
        if k == 1 {
            tries += 1;
            hits += ranked.first().map_or(0, |r| r.success as u64);
        } else {
            for r in ranked.iter().take(k) {
                tries += 1;
                hits += r.success as u64;
            }
        }
    }
    wilson(hits, tries)
}

/// Which rows a stage combination keeps.
type Keep = fn(&CandidateRow) -> bool;

/// One stage combination's numbers.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AblationRow {
    pub stages: String,
    pub precision: Rate,
    pub success_at1: Rate,
}

/// The stage ablation of a run's rows, by the detector that proposed them.
pub fn ablate(rows: &[CandidateRow], frame_count: usize, params: &RankParams) -> Vec<AblationRow> {
    match rows.first().map(|r| r.detector.as_str()) {
        None | Some("edge") => ablate_edge(rows, frame_count, params),
        Some("pas_platt") => ablate_ranked(
            rows,
            frame_count,
            [
                "hypotheses",
                "hypotheses+antipodal",
                "hypotheses+antipodal+handles",
            ],
        ),
        // An external detector's own stages, its handles in its own rank order.
        Some(_) => ablate_ranked(rows, frame_count, ["stage1", "stage1+2", "stage1+2+3"]),
    }
}

/// The rows `keep` keeps, with success@1 when each frame's first by `rank` is executed.
fn ablation_row<'a>(
    name: &str,
    rows: &'a [CandidateRow],
    frame_count: usize,
    keep: Keep,
    rank: impl Fn(&[&'a CandidateRow]) -> Vec<&'a CandidateRow>,
) -> AblationRow {
    let kept: Vec<&CandidateRow> = rows.iter().filter(|r| keep(r)).collect();
    AblationRow {
        stages: name.to_string(),
        precision: wilson(
            kept.iter().filter(|r| r.label == 1).count() as u64,
            kept.len() as u64,
        ),
        success_at1: success_at(rows, frame_count, rank, 1),
    }
}

/// The edge detector: precision and success@1 for gap only, gap + parallel,
/// gap + occlusion and all three, each ranked by the cost function.
fn ablate_edge(rows: &[CandidateRow], frame_count: usize, params: &RankParams) -> Vec<AblationRow> {
    let combos: [(&str, Keep); 4] = [
        ("gap", |_| true),
        ("gap+parallel", |r| r.pass_parallel == 1),
        ("gap+occlusion", |r| r.pass_occlusion == 1),
        ("gap+parallel+occlusion", |r| {
            r.pass_parallel == 1 && r.pass_occlusion == 1
        }),
    ];
    combos
        .iter()
        .map(|&(name, keep)| {
            ablation_row(name, rows, frame_count, keep, |f| {
                rank_frame(f, keep, params)
            })
        })
        .collect()
}

/// The Pas & Platt baseline: hypotheses, + antipodal, + handles. Its handle
/// step clusters antipodal grasps, so it has no meaning without them. With
/// the handle step off nothing orders the survivors: the first in sample
/// order (candidate id; the samples are drawn at random) is executed, as a
/// hypothesis drawn at random would be; the handles go by their recorded rank.
/// A detector whose stages are nested and whose handles are ranked: each
/// stage's hypotheses in the detector's order, the last stage by its rank.
fn ablate_ranked(rows: &[CandidateRow], frame_count: usize, names: [&str; 3]) -> Vec<AblationRow> {
    let second: Keep = |r| r.pass_parallel == 1;
    let handle: Keep = |r| r.rank.is_some();
    vec![
        ablation_row(
            names[0],
            rows,
            frame_count,
            |_| true,
            |f| kept_by(f, |_| true, |r| r.candidate),
        ),
        ablation_row(names[1], rows, frame_count, second, |f| {
            kept_by(f, second, |r| r.candidate)
        }),
        ablation_row(names[2], rows, frame_count, handle, |f| {
            kept_by(f, handle, |r| r.rank)
        }),
    ]
}

/// The rows of a frame `keep` keeps, ordered by `key`.
fn kept_by<'a, K: Ord>(
    frame: &[&'a CandidateRow],
    keep: Keep,
    key: fn(&CandidateRow) -> K,
) -> Vec<&'a CandidateRow> {
    let mut kept: Vec<&CandidateRow> = frame.iter().copied().filter(|r| keep(r)).collect();
    kept.sort_by_key(|r| key(r));
    kept
}

/// One point of the weight simplex.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepRow {
    pub w1: f64,
    pub w2: f64,
    pub w3: f64,
    pub at1: Rate,
    pub at5: Rate,
}

/// Every (w1, w2, w3) with w_i = k_i / (steps - 1) summing to 1, ranking the
/// valid handles (all three stages passed) of each frame.
pub fn sweep(
    rows: &[CandidateRow],
    frame_count: usize,
    steps: usize,
    params: &RankParams,
) -> Vec<SweepRow> {
    let n = steps.max(2) - 1;
    let valid = |r: &CandidateRow| r.pass_parallel == 1 && r.pass_occlusion == 1;
    let mut out = Vec::new();
    for i in 0..=n {
        for j in 0..=n - i {
            let w = [i, j, n - i - j].map(|k| k as f64 / n as f64);
            let p = RankParams { w, ..*params };
            out.push(SweepRow {
                w1: w[0],
                w2: w[1],
                w3: w[2],
                at1: success_at(rows, frame_count, |f| rank_frame(f, valid, &p), 1),
                at5: success_at(rows, frame_count, |f| rank_frame(f, valid, &p), 5),
            });
        }
    }
    out
}

/// The sweep point with the best success@1 (ties: better success@5, then the first).
pub fn best(sweep: &[SweepRow]) -> Option<&SweepRow> {
    sweep.iter().reduce(|a, b| {
        let better = b.at1.rate > a.at1.rate + 1e-12
            || ((b.at1.rate - a.at1.rate).abs() <= 1e-12 && b.at5.rate > a.at5.rate + 1e-12);
        if better { b } else { a }
    })
}

/// A heat map of success@1 over the weight simplex (w1 bottom left, w2 top,
/// w3 bottom right; blue the sweep's worst, red its best), the best point ringed.
pub fn sweep_heatmap(sweep: &[SweepRow], steps: usize) -> crate::sensor::canvas::Canvas {
    use crate::sensor::canvas::Canvas;
    let (w, h) = (520usize, 470usize);
    let mut c = Canvas::new(w, h, [255, 255, 255]);
    let corners = [(30.0, 440.0), (260.0, 30.0), (490.0, 440.0)]; // w1, w2, w3
    let n = steps.max(2) as f64 - 1.0;
    // Blue (worst in the sweep) to red (best), so that differences show.
    let (lo, hi) = sweep.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
        (lo.min(p.at1.rate), hi.max(p.at1.rate))
    });
    let colour = |v: f64| {
        let v = if hi > lo {
            ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
        } else {
            0.5
        };
        [
            (255.0 * v) as u8,
            (60.0 + 120.0 * (1.0 - (2.0 * v - 1.0).abs())) as u8,
            (255.0 * (1.0 - v)) as u8,
        ]
    };
    for y in 0..h {
        for x in 0..w {
            let (px, py) = (x as f64, y as f64);
            let (a, b, cc) = (corners[0], corners[1], corners[2]);
            let det = (b.1 - cc.1) * (a.0 - cc.0) + (cc.0 - b.0) * (a.1 - cc.1);
            let l1 = ((b.1 - cc.1) * (px - cc.0) + (cc.0 - b.0) * (py - cc.1)) / det;
            let l2 = ((cc.1 - a.1) * (px - cc.0) + (a.0 - cc.0) * (py - cc.1)) / det;
            let l3 = 1.0 - l1 - l2;
            if l1 < 0.0 || l2 < 0.0 || l3 < 0.0 {
                continue;
            }
            let (i, j) = ((l1 * n).round(), (l2 * n).round());
            if let Some(p) = sweep
                .iter()
                .find(|s| (s.w1 * n - i).abs() < 0.5 && (s.w2 * n - j).abs() < 0.5)
            {
                c.put(x as i64, y as i64, colour(p.at1.rate));
            }
        }
    }
    if let Some(b) = best(sweep) {
        let (x, y) = (
            b.w1 * corners[0].0 + b.w2 * corners[1].0 + b.w3 * corners[2].0,
            b.w1 * corners[0].1 + b.w2 * corners[1].1 + b.w3 * corners[2].1,
        );
        for k in 0..64 {
            let t = k as f64 / 64.0 * std::f64::consts::TAU;
            c.put(
                (x + 9.0 * t.cos()) as i64,
                (y + 9.0 * t.sin()) as i64,
                [0, 0, 0],
            );
        }
    }
    c.number(8, 445, 1, [0, 0, 0], 3);
    c.number(250, 6, 2, [0, 0, 0], 3);
    c.number(495, 445, 3, [0, 0, 0], 3);
    c
}

/// The detector's default ranking (weights included).
fn default_ranking() -> RankParams {
    RankParams::from_config(&crate::detector::DetectorConfig::default())
}

/// A complete run's rows (all of one detector) and its frame count
/// (summary.json's `scenes`).
fn read_run(run: &Path) -> Result<(Vec<CandidateRow>, usize)> {
    let path = run.join("candidates.csv");
    let rows = read_candidates(&path)?;
    if let Some(first) = rows.first()
        && let Some(r) = rows.iter().find(|r| r.detector != first.detector)
    {
        return Err(Error::input(
            &path,
            format!(
                "row of scene {} candidate {} is of detector {:?}, the first of {:?}: one run is one detector",
                r.scene, r.candidate, r.detector, first.detector
            ),
        ));
    }
    let summary = crate::eval::nightly::read_baseline(&run.join("summary.json"))?;
    Ok((rows, summary.scenes))
}

fn csv_bytes<R: Serialize>(header: &[&str], rows: impl IntoIterator<Item = R>) -> Result<Vec<u8>> {
    let output = |e: csv::Error| Error::Output(format!("CSV: {e}"));
    let mut csv = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    csv.write_record(header).map_err(output)?;
    for r in rows {
        csv.serialize(r).map_err(output)?;
    }
    csv.into_inner()
        .map_err(|e| Error::Output(format!("CSV: {e}")))
}

/// `ablation.md` and `ablation.csv` of an ablation table.
pub fn ablation_files(table: &[AblationRow]) -> Result<(String, Vec<u8>)> {
    let mut md = String::from("| stages | precision | success@1 |\n|---|---|---|\n");
    for r in table {
        md.push_str(&format!(
            "| {} | {} | {} |\n",
            r.stages, r.precision, r.success_at1
        ));
    }
    let f = |v: f64| format!("{v:.6}");
    let csv = csv_bytes(
        &[
            "stages",
            "precision",
            "precision_lo",
            "precision_hi",
            "n",
            "success_at1",
            "success_lo",
            "success_hi",
            "frames",
        ],
        table.iter().map(|r| {
            [
                r.stages.clone(),
                f(r.precision.rate),
                f(r.precision.lo),
                f(r.precision.hi),
                r.precision.n.to_string(),
                f(r.success_at1.rate),
                f(r.success_at1.lo),
                f(r.success_at1.hi),
                r.success_at1.n.to_string(),
            ]
        }),
    )?;
    Ok((md, csv))
}

/// `edgegrasp ablate`: the stage ablation of a complete run folder, added to it.
pub fn run_ablate(run: &Path) -> Result<()> {
    let mut dir = crate::eval::rundir::RunDir::extend(run)?;
    let (rows, frames) = read_run(run)?;
    let (md, csv) = ablation_files(&ablate(&rows, frames, &default_ranking()))?;
    crate::out!("{md}");
    dir.write("ablation.csv", &csv)?;
    dir.write("ablation.md", md.as_bytes())?;
    dir.publish()?;
    Ok(())
}

/// The largest sweep grid (points along each edge of the simplex).
pub const MAX_SWEEP_STEPS: usize = 101;

/// `edgegrasp sweep`: the cost-weight sweep of a complete run folder, added to it.
pub fn run_sweep(run: &Path, steps: usize) -> Result<()> {
    if !(2..=MAX_SWEEP_STEPS).contains(&steps) {
        return Err(Error::Usage(format!(
            "--steps must be within 2..={MAX_SWEEP_STEPS}, got {steps}"
        )));
    }
    let mut dir = crate::eval::rundir::RunDir::extend(run)?;
    let (rows, frames) = read_run(run)?;
    if let Some(r) = rows.iter().find(|r| r.detector != "edge") {
        return Err(Error::input(
            run.join("candidates.csv"),
            format!(
                "a run of detector '{}': sweep varies the edge detector's cost weights, which no other detector has",
                r.detector
            ),
        ));
    }
    let params = default_ranking();
    let points = sweep(&rows, frames, steps, &params);
    let csv = csv_bytes(
        &[
            "w1", "w2", "w3", "at1", "at1_lo", "at1_hi", "at1_n", "at5", "at5_lo", "at5_hi",
            "at5_n",
        ],
        points.iter().map(|p| {
            (
                p.w1, p.w2, p.w3, p.at1.rate, p.at1.lo, p.at1.hi, p.at1.n, p.at5.rate, p.at5.lo,
                p.at5.hi, p.at5.n,
            )
        }),
    )?;
    let png = sweep_heatmap(&points, steps).png()?;
    let best = best(&points).ok_or_else(|| Error::Usage("empty sweep".into()))?;
    let w = params.w;
    let dist =
        ((best.w1 - w[0]).powi(2) + (best.w2 - w[1]).powi(2) + (best.w3 - w[2]).powi(2)).sqrt();
    crate::outln!(
        "best weights w1 = {:.2}, w2 = {:.2}, w3 = {:.2}: success@1 {}, success@5 {}; {:.2} from the default ({:.2}, {:.2}, {:.2})",
        best.w1,
        best.w2,
        best.w3,
        best.at1,
        best.at5,
        dist,
        w[0],
        w[1],
        w[2]
    );
    dir.write("sweep.csv", &csv)?;
    dir.write("sweep.png", &png)?;
    for f in dir.publish()? {
        crate::outln!("  {}", f.display());
    }
    Ok(())
}
