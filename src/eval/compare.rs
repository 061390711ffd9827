//! `edgegrasp compare`: two runs of one suite (the paper's detector and the
//! Pas & Platt baseline, typically) side by side as the paper's Table 2:
//! hypothesis-stage and overall precision, then success@1, coverage and
//! detection time, each difference with a two-sided two-proportion test, and
//! the paper's own figures for each detector beside them.

use super::metrics::{Rate, drop_p_value};
use super::summary::Summary;
use crate::baselines::DetectorKind;
use serde::Serialize;

/// One compared metric: rates as fractions.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ComparedMetric {
    pub metric: String,
    pub a: Rate,
    pub b: Rate,
    /// a - b.
    pub difference: f64,
    /// Two-sided p of the pooled two-proportion z test (1 without data).
    pub p: f64,
    /// The paper's figure (%) for each run's detector in this setting, where it gives one.
    pub paper_a: Option<u32>,
    pub paper_b: Option<u32>,
}

/// The paper's Table 2 (%): (hypotheses, overall) for single objects and clutter.
fn paper(kind: DetectorKind, single: bool) -> Option<[u32; 2]> {
    match (kind, single) {
        (DetectorKind::Edge, true) => Some([85, 94]),
        (DetectorKind::Edge, false) => Some([82, 93]),
        (DetectorKind::PasPlatt, true) => Some([73, 88]),
        (DetectorKind::PasPlatt, false) => Some([51, 73]),
        (DetectorKind::External, _) => None,
    }
}

/// Two-sided p that two rates differ.
pub fn two_sided_p(a: &Rate, b: &Rate) -> f64 {
    let (one, other) = ((a.successes(), a.n), (b.successes(), b.n));
    (2.0 * drop_p_value(one, other).min(drop_p_value(other, one))).min(1.0)
}

/// The compared metrics of two runs of one suite; an error names what differs.
pub fn compare_runs(a: &Summary, b: &Summary) -> Result<Vec<ComparedMetric>, String> {
    if a.suite_sha256 != b.suite_sha256 {
        return Err(format!(
            "the runs are of different suites ({} and {}): they saw different frames",
            a.suite, b.suite
        ));
    }
    // The paper's single-object figures where the suite is single objects
    // (its per-object table is filled), its clutter figures otherwise.
    let single = !a.per_object.is_empty();
    let none = Rate {
        rate: 0.0,
        lo: 0.0,
        hi: 1.0,
        n: 0,
    };
    let get = |s: &Summary, group: &str, key: &str| -> Rate {
        match group {
            "precision" => s.precision.get(key).copied(),
            "success" => s.success.get(key).copied(),
            _ => Some(s.coverage),
        }
        .unwrap_or(none)
    };
    let rows = [
        (
            "precision, hypotheses (stage 1)",
            "precision",
            "stage1",
            Some(0),
        ),
        (
            "precision, overall (stage 3)",
            "precision",
            "stage3",
            Some(1),
        ),
        ("success@1", "success", "at1", None),
        // Every executed hypothesis: what a change of the physics moves
        // first, where the top-ranked handles are the easy ones.
        ("success, all hypotheses", "success", "all", None),
        ("coverage", "coverage", "", None),
    ];
    Ok(rows
        .iter()
        .map(|&(metric, group, key, column)| {
            let (ra, rb) = (get(a, group, key), get(b, group, key));
            ComparedMetric {
                metric: metric.to_string(),
                a: ra,
                b: rb,
                difference: ra.rate - rb.rate,
                p: two_sided_p(&ra, &rb),
                paper_a: column.and_then(|c| Some(paper(a.detector, single)?[c])),
                paper_b: column.and_then(|c| Some(paper(b.detector, single)?[c])),
            }
        })
        .collect())
}

/// The detector's name as `--detector` spells it.
pub fn name(kind: DetectorKind) -> &'static str {
    match kind {
        DetectorKind::Edge => "edge",
        DetectorKind::PasPlatt => "pas_platt",
        DetectorKind::External => "external",
    }
}

/// `compare.md`: the table, the detection times, and what the paper's figures are.
pub fn markdown(a: &Summary, b: &Summary, rows: &[ComparedMetric]) -> String {
    let (na, nb) = (a.detector_label(), b.detector_label());
    let (ta, tb) = (1e3 * a.trial_timestep_s, 1e3 * b.trial_timestep_s);
    let same = if ta == tb {
        "hand, labels and physics for both".to_string()
    } else {
        format!("hand and labels for both; the trials step {ta} ms (A) and {tb} ms (B)")
    };
    let mut md = format!(
        "# edgegrasp compare: `{}` ({} scenes), A = {na}, B = {nb}\n\n\
         The same frames, {same}. Intervals: Wilson 95 %; p: two-sided two-proportion z test.\n\n\
         | metric | A: {na} | B: {nb} | A - B | p | paper, {na} | paper, {nb} |\n|---|---|---|---|---|---|---|\n",
        a.suite, a.scenes
    );
    let show = |v: Option<u32>| v.map_or("-".into(), |v| format!("{v} %"));
    for r in rows {
        let measured = r.a.n > 0 && r.b.n > 0;
        let (difference, p) = if measured {
            (
                format!("{:+.1} pts", 100.0 * r.difference),
                format!("{:.4}", r.p),
            )
        } else {
            ("-".into(), "-".into())
        };
        md.push_str(&format!(
            "| {} | {} | {} | {difference} | {p} | {} | {} |\n",
            r.metric,
            r.a,
            r.b,
            show(r.paper_a),
            show(r.paper_b)
        ));
    }
    let time = |s: &Summary| {
        s.timing_ms
            .get("detect")
            .map_or("-".into(), |t| format!("{:.0} / {:.0} ms", t.median, t.p95))
    };
    md.push_str(&format!(
        "\nDetection time per frame (median / p95): A {}, B {}.\n\n\
         The paper's figures come from two papers' own setups; Pas & Platt's overall figure is after their SVM classifier, \
         which is not part of this baseline (its stage 3 is their handle step).\n",
        time(a),
        time(b)
    ));
    md
}
