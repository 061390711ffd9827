//! Seed stability (`edgegrasp stability`): the suite run under K suite seeds
//! (the suite's own seed, then seed + 1, ...: new scenes of the same mix each
//! time), and each gated metric's spread across seeds beside the spread its
//! Wilson interval implies. A Wilson interval treats every trial as
//! independent; hypotheses of one scene are not, so where the spread across
//! seeds is wider than the interval says (ratio > 1), the interval is too
//! narrow for a claim about new scenes.

use super::metrics::Rate;
use super::run::{EvalConfig, evaluate};
use crate::error::Result;
use crate::scene::Suite;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One metric across the seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetricSpread {
    pub metric: String,
    /// The metric under each seed, in seed order.
    pub rates: Vec<Rate>,
    /// Mean of the rates, and their sample standard deviation across seeds.
    pub mean: f64,
    pub sd_across_seeds: f64,
    /// The standard error the Wilson intervals imply: their mean half-width / 1.96.
    pub sd_wilson: f64,
    /// sd_across_seeds / sd_wilson: about 1 where the intervals are honest.
    pub ratio: Option<f64>,
}

/// `stability.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stability {
    pub suite: String,
    pub seeds: Vec<u64>,
    pub metrics: Vec<MetricSpread>,
}

/// The suite with another seed: its scenes are new draws of the same mix.
pub fn reseeded(suite: &Suite, seed: u64) -> Suite {
    Suite {
        seed,
        sha256: crate::files::sha256_hex(format!("{} seed {seed}", suite.sha256).as_bytes()),
        ..suite.clone()
    }
}

/// Each metric's spread from its per-seed rates.
pub fn spread(metric: &str, rates: Vec<Rate>) -> MetricSpread {
    let k = rates.len() as f64;
    let mean = rates.iter().map(|r| r.rate).sum::<f64>() / k.max(1.0);
    let sd_across_seeds = if rates.len() > 1 {
        (rates.iter().map(|r| (r.rate - mean).powi(2)).sum::<f64>() / (k - 1.0)).sqrt()
    } else {
        0.0
    };
    let sd_wilson = rates.iter().map(|r| (r.hi - r.lo) / 2.0).sum::<f64>() / k.max(1.0) / 1.96;
    MetricSpread {
        metric: metric.to_string(),
        rates,
        mean,
        sd_across_seeds,
        sd_wilson,
        ratio: (sd_wilson > 0.0 && k > 1.0).then(|| sd_across_seeds / sd_wilson),
    }
}

/// Runs the suite under `seeds` seeds, reporting each after it finishes.
pub fn stability(
    suite: &Suite,
    config: &EvalConfig,
    seeds: usize,
    mut done: impl FnMut(u64, &super::summary::Summary),
) -> Result<Stability> {
    let seed_list: Vec<u64> = (0..seeds as u64)
        .map(|k| suite.seed.wrapping_add(k))
        .collect();
    let mut per_metric: BTreeMap<String, Vec<Rate>> = BTreeMap::new();
    for &seed in &seed_list {
        let evaluation = evaluate(&reseeded(suite, seed), config)?;
        done(seed, &evaluation.summary);
        for (name, r) in super::nightly::metrics(&evaluation.summary) {
            per_metric.entry(name).or_default().push(r);
        }
    }
    Ok(Stability {
        suite: suite.name.clone(),
        seeds: seed_list,
        metrics: per_metric
            .into_iter()
            .map(|(name, rates)| spread(&name, rates))
            .collect(),
    })
}

/// `stability.md`: one row per metric.
pub fn markdown(s: &Stability) -> String {
    let mut md = format!(
        "# Seed stability: `{}`, {} seeds ({})\n\n\
         | metric | per seed (%) | mean | sd across seeds | sd the Wilson intervals imply | ratio |\n\
         |---|---|---|---|---|---|\n",
        s.suite,
        s.seeds.len(),
        s.seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    );
    for m in &s.metrics {
        md.push_str(&format!(
            "| {} | {} | {:.1} % | {:.1} pts | {:.1} pts | {} |\n",
            m.metric,
            m.rates
                .iter()
                .map(|r| format!("{:.1}", 100.0 * r.rate))
                .collect::<Vec<_>>()
                .join(", "),
            100.0 * m.mean,
            100.0 * m.sd_across_seeds,
            100.0 * m.sd_wilson,
            m.ratio.map_or("-".into(), |r| format!("{r:.2}"))
        ));
    }
    md.push_str(
        "\nA ratio near 1: the Wilson interval is as wide as the spread over new scenes; \
         above 1 (hypotheses of one scene succeed or fail together): the interval is too narrow \
         for a claim about new scenes; well below 1 with few seeds is chance.\n",
    );
    md
}
