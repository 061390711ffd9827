//! The nightly gate: a run's summary against a committed baseline. A metric
//! regresses when it drops by more than 2 points and the one-sided
//! two-proportion test gives p < 0.01, so small samples cannot fail a night.

use super::metrics::{Rate, drop_p_value};
use super::run::Summary;
use serde::Serialize;

/// A drop must exceed this (rate, i.e. 2 points) ...
pub const MIN_DROP: f64 = 0.02;
/// ... and be this unlikely by chance.
pub const MAX_P: f64 = 0.01;

/// One metric, then and now.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MetricComparison {
    pub metric: String,
    pub baseline: Rate,
    pub now: Rate,
    /// now - baseline (rate).
    pub difference: f64,
    /// One-sided p-value of the drop.
    pub p: f64,
    pub regressed: bool,
}

fn successes(r: &Rate) -> u64 {
    (r.rate * r.n as f64).round() as u64
}

/// Every precision and success metric present in both summaries.
pub fn compare(baseline: &Summary, now: &Summary) -> Vec<MetricComparison> {
    let groups = [
        ("precision", &baseline.precision, &now.precision),
        ("success", &baseline.success, &now.success),
    ];
    let mut out = Vec::new();
    for (group, base, cur) in groups {
        for (name, b) in base {
            let Some(n) = cur.get(name) else { continue };
            let p = drop_p_value((successes(b), b.n), (successes(n), n.n));
            let difference = n.rate - b.rate;
            out.push(MetricComparison {
                metric: format!("{group}.{name}"),
                baseline: *b,
                now: *n,
                difference,
                p,
                regressed: -difference > MIN_DROP && p < MAX_P,
            });
        }
    }
    out
}

/// The comparison as a markdown table.
pub fn markdown(rows: &[MetricComparison], crashed: &[String]) -> String {
    let pct = |r: &Rate| format!("{:.1} % (n = {})", 100.0 * r.rate, r.n);
    let mut md =
        String::from("| metric | baseline | now | difference | p | |\n|---|---|---|---|---|---|\n");
    for r in rows {
        md.push_str(&format!(
            "| {} | {} | {} | {:+.1} pts | {:.4} | {} |\n",
            r.metric,
            pct(&r.baseline),
            pct(&r.now),
            100.0 * r.difference,
            r.p,
            if r.regressed { "REGRESSION" } else { "" }
        ));
    }
    for c in crashed {
        md.push_str(&format!("\ncrashed: {c}\n"));
    }
    md
}
