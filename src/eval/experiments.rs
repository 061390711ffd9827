//! The experiments that need no re-simulation: stage ablations and
//! cost-weight sweeps, computed from `candidates.csv` alone (stages only
//! filter and the cost only orders).

use super::metrics::{Rate, wilson};
use super::run::CandidateRow;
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

/// Cost weights (w1, w2, w3) and the c_z normalisation floor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Weights {
    pub w1: f64,
    pub w2: f64,
    pub w3: f64,
}

/// The rows of one frame that survive `keep`, best first: ascending f_c with
/// c_z normalised over the survivors (floor `c_z_min_range`), undefined cost
/// last, then by candidate id.
pub fn rank_frame<'a>(
    rows: &[&'a CandidateRow],
    keep: impl Fn(&CandidateRow) -> bool,
    w: Weights,
    c_z_min_range: f64,
) -> Vec<&'a CandidateRow> {
    let mut kept: Vec<&CandidateRow> = rows.iter().copied().filter(|r| keep(r)).collect();
    let with_features = |r: &&&CandidateRow| r.a_b.is_some() && r.a_axis.is_some();
    let (lo, hi) = kept
        .iter()
        .filter(with_features)
        .fold((f64::MAX, f64::MIN), |(lo, hi), r| {
            (lo.min(r.c_z), hi.max(r.c_z))
        });
    let cost = |r: &CandidateRow| -> f64 {
        match (r.a_b, r.a_axis) {
            (Some(a_b), Some(a_axis)) => {
                let z = crate::detector::cost::normalise_depth(r.c_z, (lo, hi), c_z_min_range);
                w.w1 * a_b + w.w2 * a_axis + w.w3 * z
            }
            _ => f64::INFINITY,
        }
    };
    kept.sort_by(|a, b| {
        cost(a)
            .total_cmp(&cost(b))
            .then(a.candidate.cmp(&b.candidate))
    });
    kept
}

fn frames(rows: &[CandidateRow]) -> BTreeMap<usize, Vec<&CandidateRow>> {
    let mut by_scene: BTreeMap<usize, Vec<&CandidateRow>> = BTreeMap::new();
    for r in rows {
        by_scene.entry(r.scene).or_default().push(r);
    }
    by_scene
}

/// success@k pooled over frames: the top k survivors of each frame; with
/// k = 1 a frame without a survivor counts as a failure (the robot has nothing to execute).
fn success_at(
    rows: &[CandidateRow],
    keep: impl Fn(&CandidateRow) -> bool + Copy,
    w: Weights,
    floor: f64,
    k: usize,
) -> Rate {
    let (mut hits, mut tries) = (0u64, 0u64);
    for frame in frames(rows).values() {
        let ranked = rank_frame(frame, keep, w, floor);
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

/// Precision and success@1 for gap only, gap + parallel, gap + occlusion and all three.
pub fn ablate(rows: &[CandidateRow], w: Weights, c_z_min_range: f64) -> Vec<AblationRow> {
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
            let kept: Vec<&CandidateRow> = rows.iter().filter(|r| keep(r)).collect();
            AblationRow {
                stages: name.to_string(),
                precision: wilson(
                    kept.iter().filter(|r| r.label == 1).count() as u64,
                    kept.len() as u64,
                ),
                success_at1: success_at(rows, keep, w, c_z_min_range, 1),
            }
        })
        .collect()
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
pub fn sweep(rows: &[CandidateRow], steps: usize, c_z_min_range: f64) -> Vec<SweepRow> {
    let n = steps.max(2) - 1;
    let valid = |r: &CandidateRow| r.pass_parallel == 1 && r.pass_occlusion == 1;
    let mut out = Vec::new();
    for i in 0..=n {
        for j in 0..=n - i {
            let w = Weights {
                w1: i as f64 / n as f64,
                w2: j as f64 / n as f64,
                w3: (n - i - j) as f64 / n as f64,
            };
            out.push(SweepRow {
                w1: w.w1,
                w2: w.w2,
                w3: w.w3,
                at1: success_at(rows, valid, w, c_z_min_range, 1),
                at5: success_at(rows, valid, w, c_z_min_range, 5),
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
