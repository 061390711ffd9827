//! Which physics engine executes the trials (`eval --engine`), and how far
//! MuJoCo and rapier3d agree when both do: success per engine, agreement,
//! Cohen's kappa of success with a seeded bootstrap interval over the
//! hypotheses, the confusion table of outcome classes, and how far each
//! MuJoCo-settled scene moves when rapier holds it for a second.

use super::metrics::{Rate, wilson};
use super::summary::{CandidateRow, Spread, spread};
use crate::sim::trial::Outcome;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The engine (or engines) that execute each hypothesis.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Engine {
    /// MuJoCo 2.2 alone (the harness's reference).
    #[default]
    Mujoco,
    /// rapier3d alone: `outcome` and `success` are rapier's.
    Rapier,
    /// Both: `outcome` is MuJoCo's, `outcome_rapier` rapier's.
    Both,
}

/// Bootstrap resamples of the kappa interval.
pub const BOOTSTRAP_RESAMPLES: usize = 1000;
/// Seed of the bootstrap.
pub const BOOTSTRAP_SEED: u64 = 0x006B_6170_7061;

/// How far the two engines agree over a run's hypotheses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnginesSummary {
    pub mujoco: Rate,
    pub rapier: Rate,
    /// Hypotheses whose success both engines agree on.
    pub agreement: Rate,
    /// Cohen's kappa of success, with its 95 % bootstrap interval (None when
    /// chance agreement is 1: one class only).
    pub kappa: Option<f64>,
    pub kappa_lo: Option<f64>,
    pub kappa_hi: Option<f64>,
    /// MuJoCo's outcome class -> rapier's -> hypotheses.
    pub confusion: BTreeMap<String, BTreeMap<String, usize>>,
    /// Largest displacement of any object (mm) over each scene's 1 s held
    /// in rapier from MuJoCo's settled poses.
    pub settle_drift_mm: Spread,
    pub settle_drift_max_mm: f64,
}

/// Cohen's kappa of two binary ratings; None when chance agreement is 1.
pub fn kappa(pairs: &[(bool, bool)]) -> Option<f64> {
    let n = pairs.len() as f64;
    if n == 0.0 {
        return None;
    }
    let agree = pairs.iter().filter(|(a, b)| a == b).count() as f64 / n;
    let pa = pairs.iter().filter(|(a, _)| *a).count() as f64 / n;
    let pb = pairs.iter().filter(|(_, b)| *b).count() as f64 / n;
    let chance = pa * pb + (1.0 - pa) * (1.0 - pb);
    (chance < 1.0 - 1e-12).then(|| (agree - chance) / (1.0 - chance))
}

/// The 2.5 and 97.5 % points of kappa over `BOOTSTRAP_RESAMPLES` seeded
/// resamples of the pairs (resamples with one class only are left out).
pub fn kappa_interval(pairs: &[(bool, bool)]) -> Option<(f64, f64)> {
    if pairs.is_empty() {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
    let n = pairs.len();
    let mut draws: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .filter_map(|_| {
            let sample: Vec<(bool, bool)> = (0..n)
                .map(|_| {
                    pairs[((crate::geometry::uniform(&mut rng) * n as f64) as usize).min(n - 1)]
                })
                .collect();
            kappa(&sample)
        })
        .collect();
    if draws.is_empty() {
        return None;
    }
    draws.sort_by(f64::total_cmp);
    let at = |q: f64| draws[((draws.len() - 1) as f64 * q).round() as usize];
    Some((at(0.025), at(0.975)))
}

/// The engines' agreement over the rows executed in both, and the settling
/// drifts (m) of the scenes; None when no row has a rapier outcome.
pub fn summarize(rows: &[&CandidateRow], drifts_m: &[f64]) -> Option<EnginesSummary> {
    let both: Vec<(&CandidateRow, Outcome)> = rows
        .iter()
        .filter_map(|r| r.outcome_rapier.map(|o| (*r, o)))
        .collect();
    if both.is_empty() {
        return None;
    }
    let pairs: Vec<(bool, bool)> = both
        .iter()
        .map(|(r, o)| (r.outcome == Outcome::Success, *o == Outcome::Success))
        .collect();
    let n = pairs.len() as u64;
    let count = |f: fn(&(bool, bool)) -> bool| pairs.iter().filter(|p| f(p)).count() as u64;
    let mut confusion: BTreeMap<String, BTreeMap<String, usize>> = BTreeMap::new();
    for (r, o) in &both {
        *confusion
            .entry(r.outcome.as_str().to_string())
            .or_default()
            .entry(o.as_str().to_string())
            .or_insert(0) += 1;
    }
    let interval = kappa_interval(&pairs);
    let mm: Vec<f64> = drifts_m.iter().map(|d| d * 1e3).collect();
    Some(EnginesSummary {
        mujoco: wilson(count(|p| p.0), n),
        rapier: wilson(count(|p| p.1), n),
        agreement: wilson(count(|p| p.0 == p.1), n),
        kappa: kappa(&pairs),
        kappa_lo: interval.map(|i| i.0),
        kappa_hi: interval.map(|i| i.1),
        confusion,
        settle_drift_max_mm: mm.iter().copied().fold(0.0, f64::max),
        settle_drift_mm: spread(mm),
    })
}

/// The report's section on the engines, with the disagreeing hypotheses
/// (scene and candidate, to replay) listed.
pub fn report_md(s: &EnginesSummary, rows: &[CandidateRow]) -> String {
    let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
    let mut md = format!(
        "\n## MuJoCo against rapier3d\n\n\
         Every hypothesis executed in both engines (the same world, hand and protocol).\n\n\
         | | rate |\n|---|---|\n\
         | success, MuJoCo | {} |\n| success, rapier3d | {} |\n| agreement | {} |\n\
         | Cohen's kappa (95 % bootstrap) | {} [{}, {}] |\n\n\
         A MuJoCo-settled scene held 1 s in rapier moves its objects at most {:.2} mm \
         (median over scenes {:.2} mm, p95 {:.2} mm).\n\n\
         Outcome classes (rows MuJoCo, columns rapier3d):\n\n",
        s.mujoco,
        s.rapier,
        s.agreement,
        show(s.kappa),
        show(s.kappa_lo),
        show(s.kappa_hi),
        s.settle_drift_max_mm,
        s.settle_drift_mm.median,
        s.settle_drift_mm.p95,
    );
    let columns: std::collections::BTreeSet<&String> =
        s.confusion.values().flat_map(|m| m.keys()).collect();
    md.push_str(&format!(
        "| MuJoCo \\ rapier3d | {} |\n|---|{}\n",
        columns
            .iter()
            .map(|c| c.as_str())
            .collect::<Vec<_>>()
            .join(" | "),
        "---|".repeat(columns.len())
    ));
    for (row, counts) in &s.confusion {
        let cells: Vec<String> = columns
            .iter()
            .map(|c| counts.get(*c).map_or("0".into(), |n| n.to_string()))
            .collect();
        md.push_str(&format!("| {row} | {} |\n", cells.join(" | ")));
    }
    let disagree: Vec<&CandidateRow> = rows
        .iter()
        .filter(|r| {
            r.outcome_rapier
                .is_some_and(|o| (o == Outcome::Success) != (r.outcome == Outcome::Success))
        })
        .collect();
    md.push_str(&format!(
        "\n{} hypotheses succeed in one engine only (to look at one: `edgegrasp scene --suite S \
         --index SCENE --out D`, then `edgegrasp replay --scene D --candidate C --out R`):\n\n\
         | scene | candidate | object | MuJoCo | rapier3d |\n|---|---|---|---|---|\n",
        disagree.len()
    ));
    for r in disagree.iter().take(50) {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} |\n",
            r.scene,
            r.candidate,
            r.object,
            r.outcome.as_str(),
            r.outcome_rapier.map_or("-", |o| o.as_str())
        ));
    }
    if disagree.len() > 50 {
        md.push_str(&format!(
            "\n({} more in candidates.csv.)\n",
            disagree.len() - 50
        ));
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kappa_of_hand_counted_tables() {
        // 40 agree on success, 40 on failure, 10 + 10 disagree: po 0.8, pe 0.5.
        let mut pairs = vec![(true, true); 40];
        pairs.extend(vec![(false, false); 40]);
        pairs.extend(vec![(true, false); 10]);
        pairs.extend(vec![(false, true); 10]);
        assert!((kappa(&pairs).unwrap() - 0.6).abs() < 1e-12);
        let (lo, hi) = kappa_interval(&pairs).unwrap();
        assert!(
            lo < 0.6 && 0.6 < hi && lo > 0.3 && hi < 0.85,
            "[{lo}, {hi}]"
        );
        // Perfect agreement with both classes: 1; one class only: undefined.
        assert_eq!(kappa(&[(true, true), (false, false)]), Some(1.0));
        assert_eq!(kappa(&[(true, true), (true, true)]), None);
    }
}
