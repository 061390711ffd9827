//! The nightly gate: a run's summary against a committed baseline. A metric
//! regresses when it drops by more than 2 points and the one-sided
//! two-proportion test gives p < 0.01, so small samples cannot fail a night.
//!
//! The gate fails closed: a baseline recorded on other scenes (another suite,
//! or the same suite file with other content) is refused before anything
//! runs; a metric on one side only, a rate that is no proportion, n = 0 or a
//! p-value that is not a number is an error, never a pass.

use super::clear::ClearSummary;
use super::metrics::{Rate, drop_p_value};
use super::paired::{Counts, Test, minimum_detectable_drop, paired_p, totals};
use super::run::{EvalConfig, evaluate};
use super::rundir::RunDir;
use super::summary::{Crash, PerScene, Summary};
use crate::baselines::DetectorKind;
use crate::error::{Error, Result};
use crate::scene::Suite;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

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
    /// The test that decides: paired (McNemar over frames, permutation over
    /// scenes) where both runs carry per-scene counts of the same scenes,
    /// else the unpaired two-proportion test.
    pub test: Test,
    /// One-sided p-value of the drop.
    pub p: f64,
    /// The smallest drop (rate) that test flags with 80 % power on the
    /// baseline's counts, and the unpaired test's beside it; None: not even
    /// losing every success would be flagged.
    pub mdd: Option<f64>,
    pub mdd_unpaired: Option<f64>,
    pub regressed: bool,
}

/// A row of `comparison.json`: rates and drops as fractions.
#[derive(Serialize)]
struct ComparisonRecord<'a> {
    metric: &'a str,
    baseline: f64,
    now: f64,
    difference: f64,
    test: Test,
    p: f64,
    mdd: Option<f64>,
    mdd_unpaired: Option<f64>,
    regressed: bool,
}

/// `comparison.json`: one record per gated metric.
pub fn comparison_json(rows: &[MetricComparison]) -> Vec<u8> {
    let records: Vec<ComparisonRecord> = rows
        .iter()
        .map(|r| ComparisonRecord {
            metric: &r.metric,
            baseline: r.baseline.rate,
            now: r.now.rate,
            difference: r.difference,
            test: r.test,
            p: r.p,
            mdd: r.mdd,
            mdd_unpaired: r.mdd_unpaired,
            regressed: r.regressed,
        })
        .collect();
    crate::files::json_file(&records)
}

/// A metric's own seed for the permutation test and the power search (FNV-1a of its name).
fn seed_of(metric: &str) -> u64 {
    metric.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The gated metrics of a summary by name: `precision.stage1`, `success.at1`,
/// ..., `coverage`.
pub fn metrics(s: &Summary) -> BTreeMap<String, Rate> {
    super::summary::gated(&s.precision, &s.success, s.coverage)
}

/// Checks that a baseline was recorded on the scenes of `suite` and that
/// every one of its metrics is a proportion with n > 0. `baseline_path` and
/// `suite_path` name the files in the error.
pub fn check_baseline(
    base: &Summary,
    baseline_path: &Path,
    suite: &Suite,
    suite_path: &Path,
) -> Result<()> {
    let short = |h: &str| h.chars().take(12).collect::<String>();
    if base.suite != suite.name || base.suite_sha256 != suite.sha256 {
        return Err(Error::input(
            baseline_path,
            format!(
                "recorded on suite '{}' (sha256 {}), but {} is suite '{}' (sha256 {}): \
                 not the same scenes; record a baseline for it with --write-baseline",
                base.suite,
                short(&base.suite_sha256),
                suite_path.display(),
                suite.name,
                short(&suite.sha256)
            ),
        ));
    }
    // The metrics this binary measures, by name, from an empty run's summary.
    let measured = metrics(&super::summary::summarize(suite, &[], Vec::new()));
    let recorded = metrics(base);
    check_same_metrics(&recorded, &measured, baseline_path)?;
    for (name, r) in &recorded {
        r.check()
            .map_err(|m| Error::input(baseline_path, format!("{name}: {m}")))?;
    }
    check_per_scene(base.per_scene.as_ref(), &recorded, baseline_path)
}

/// The per-scene (or per-round) counts a summary carries add up to its
/// rates: a paired test on counts that are not the rate's would gate
/// something else.
fn check_per_scene(
    per_scene: Option<&PerScene>,
    rates: &BTreeMap<String, Rate>,
    path: &Path,
) -> Result<()> {
    let Some(ps) = per_scene else {
        return Ok(());
    };
    for (name, r) in rates {
        let counts = ps.counts.get(name).ok_or_else(|| {
            Error::input(
                path,
                format!("per_scene lacks {name}, which the summary rates"),
            )
        })?;
        let (k, n) = totals(counts);
        if counts.len() != ps.scenes.len() || (k, n) != (r.successes(), r.n) {
            return Err(Error::input(
                path,
                format!(
                    "per_scene counts of {name} ({k} of {n} over {} scenes) disagree with its rate ({} of {} over {} scenes)",
                    counts.len(),
                    r.successes(),
                    r.n,
                    ps.scenes.len()
                ),
            ));
        }
    }
    Ok(())
}

/// A metric on one side only is an input error naming it: the baseline then
/// belongs to another edgegrasp.
fn check_same_metrics(
    base: &BTreeMap<String, Rate>,
    now: &BTreeMap<String, Rate>,
    baseline_path: &Path,
) -> Result<()> {
    if let Some(name) = base.keys().find(|k| !now.contains_key(*k)) {
        return Err(Error::input(
            baseline_path,
            format!("has metric {name}, which this run does not measure"),
        ));
    }
    if let Some(name) = now.keys().find(|k| !base.contains_key(*k)) {
        return Err(Error::input(
            baseline_path,
            format!("lacks metric {name}, which this run measures"),
        ));
    }
    Ok(())
}

/// Compares every gated metric. The two summaries must carry the same
/// metrics, and each must be comparable (an error of the gate, exit 1, when
/// this run measured nothing). Rates are paired scene by scene where both
/// summaries hold per-scene counts of the same scenes.
pub fn compare(
    baseline: &Summary,
    now: &Summary,
    baseline_path: &Path,
) -> Result<Vec<MetricComparison>> {
    if baseline.trial_timestep_s != now.trial_timestep_s {
        return Err(Error::input(
            baseline_path,
            format!(
                "recorded with trials {} s a step, but this run steps {} s: outcomes move \
                 with the time step; record a baseline for it with --write-baseline",
                baseline.trial_timestep_s, now.trial_timestep_s
            ),
        ));
    }
    let (base, cur) = (metrics(baseline), metrics(now));
    check_same_metrics(&base, &cur, baseline_path)?;
    base.iter()
        .map(|(name, b)| {
            let paired = paired_counts(baseline.per_scene.as_ref(), now.per_scene.as_ref(), name);
            compare_rate(name, b, &cur[name], paired, baseline_path)
        })
        .collect()
}

/// Both runs' per-scene counts of `metric`, where they hold it for the same scenes.
fn paired_counts<'a>(
    base: Option<&'a PerScene>,
    now: Option<&'a PerScene>,
    metric: &str,
) -> Option<(&'a Counts, &'a Counts)> {
    let (b, n) = (base?, now?);
    if b.scenes != n.scenes {
        return None;
    }
    Some((
        b.counts.get(metric)?.as_slice(),
        n.counts.get(metric)?.as_slice(),
    ))
}

/// One gated rate, then and now (with both runs' per-scene counts where they
/// pair): an input error when the baseline's is no proportion, a gate error
/// (exit 1) when this run's cannot be compared.
fn compare_rate(
    name: &str,
    b: &Rate,
    n: &Rate,
    paired: Option<(&Counts, &Counts)>,
    baseline_path: &Path,
) -> Result<MetricComparison> {
    b.check()
        .map_err(|m| Error::input(baseline_path, format!("{name}: {m}")))?;
    n.check()
        .map_err(|m| Error::Regression(format!("{name} cannot be compared: {m}")))?;
    let seed = seed_of(name);
    let (test, p, mdd, mdd_unpaired) = match paired {
        Some((pb, pn)) => {
            let (test, p) = paired_p(pb, pn, seed);
            let mdd = |t| minimum_detectable_drop(pb, t, MIN_DROP, MAX_P, seed);
            (test, p, mdd(test), mdd(Test::Unpaired))
        }
        None => {
            let p = drop_p_value((b.successes(), b.n), (n.successes(), n.n));
            let whole = [[b.successes(), b.n]];
            let mdd = minimum_detectable_drop(&whole, Test::Unpaired, MIN_DROP, MAX_P, seed);
            (Test::Unpaired, p, mdd, mdd)
        }
    };
    if p.is_nan() {
        return Err(Error::Regression(format!(
            "{name}: the drop test gave no p-value"
        )));
    }
    let difference = n.rate - b.rate;
    Ok(MetricComparison {
        metric: name.to_string(),
        baseline: *b,
        now: *n,
        difference,
        test,
        p,
        mdd,
        mdd_unpaired,
        regressed: -difference > MIN_DROP && p < MAX_P,
    })
}

/// The clutter-removal section: this run's GSR and DR against the clear baseline's.
pub fn compare_clear(
    baseline: &ClearSummary,
    now: &ClearSummary,
    baseline_path: &Path,
) -> Result<Vec<MetricComparison>> {
    [
        ("clear.gsr", baseline.gsr, now.gsr),
        ("clear.dr", baseline.dr, now.dr),
    ]
    .iter()
    .map(|(name, b, n)| {
        let paired = paired_counts(baseline.per_round.as_ref(), now.per_round.as_ref(), name);
        compare_rate(name, b, n, paired, baseline_path)
    })
    .collect()
}

/// The detector a baseline or run was recorded with: its kind and an
/// external detector's name.
type DetectorId<'a> = (DetectorKind, Option<&'a str>);

/// Checks that a baseline was recorded with the detector this run is.
fn check_detector(recorded: DetectorId, now: DetectorId, baseline_path: &Path) -> Result<()> {
    if recorded == now {
        return Ok(());
    }
    let label = |(kind, name): DetectorId| super::summary::detector_label(kind, name).to_string();
    Err(Error::input(
        baseline_path,
        format!(
            "recorded with detector {}, but this run is {}: \
             record a baseline for it with --write-baseline",
            label(recorded),
            label(now)
        ),
    ))
}

/// Checks that a clutter-removal baseline was recorded on `suite` with `detector`.
fn check_clear_baseline(
    base: &ClearSummary,
    baseline_path: &Path,
    suite: &Suite,
    detector: DetectorId,
) -> Result<()> {
    if base.suite != suite.name || base.suite_sha256 != suite.sha256 {
        return Err(Error::input(
            baseline_path,
            format!(
                "recorded on clutter-removal suite '{}', not on the rounds of '{}' (content differs): \
                 record a baseline for it with --write-baseline",
                base.suite, suite.name
            ),
        ));
    }
    check_detector(
        (base.detector, base.detector_name.as_deref()),
        detector,
        baseline_path,
    )?;
    for (name, r) in [("gsr", base.gsr), ("dr", base.dr)] {
        r.check()
            .map_err(|m| Error::input(baseline_path, format!("{name}: {m}")))?;
    }
    let rates = BTreeMap::from([
        ("clear.gsr".to_string(), base.gsr),
        ("clear.dr".to_string(), base.dr),
    ]);
    check_per_scene(base.per_round.as_ref(), &rates, baseline_path)
}

/// Reads a clutter-removal baseline (a `clear` run's `summary.json`).
pub fn read_clear_baseline(path: &Path) -> Result<ClearSummary> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::input(path, format!("cannot read: {e}")))?;
    crate::files::from_json(&text)
        .map_err(|e| Error::input(path, format!("not a clutter-removal baseline: {e}")))
}

/// The comparison as a markdown table, crashed scenes with their error kind below.
pub fn markdown(rows: &[MetricComparison], crashed: &[Crash]) -> String {
    let pts = |d: Option<f64>| d.map_or("-".to_string(), |d| format!("{:.1} pts", 100.0 * d));
    let mut md = String::from(
        "| metric | baseline | now | difference | test | p | smallest drop it sees (80 % power) | unpaired test's | |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        md.push_str(&format!(
            "| {} | {} | {} | {:+.1} pts | {} | {:.4} | {} | {} | {} |\n",
            r.metric,
            r.baseline,
            r.now,
            100.0 * r.difference,
            match r.test {
                Test::Mcnemar => "McNemar (frames)",
                Test::Permutation => "permutation (scenes)",
                Test::Unpaired => "two-proportion",
            },
            r.p,
            pts(r.mdd),
            pts(r.mdd_unpaired),
            if r.regressed { "REGRESSION" } else { "" }
        ));
    }
    md.push_str(&format!(
        "\nA metric regresses when it drops by more than {:.0} points with one-sided p < {MAX_P}. \
         The smallest drop each test sees is simulated on the baseline's own counts \
         (each success lost with the same probability); a smaller real drop can pass unseen.\n",
        100.0 * MIN_DROP
    ));
    if !crashed.is_empty() {
        md.push_str("\n| crashed scene | error kind | message |\n|---|---|---|\n");
        for c in crashed {
            md.push_str(&format!("| {} | {} | {} |\n", c.scene, c.kind, c.message));
        }
    }
    md
}

/// Reads a baseline (a `summary.json`).
pub fn read_baseline(path: &Path) -> Result<Summary> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::input(path, format!("cannot read: {e}")))?;
    baseline_from_json(&text).map_err(|m| Error::input(path, m))
}

/// A baseline from the text of a `summary.json`.
pub fn baseline_from_json(text: &str) -> Result<Summary, String> {
    crate::files::from_json(text).map_err(|e| format!("not a baseline: {e}"))
}

/// Fails unless a file can be created in `dir` (checked before a long run).
fn check_writable(dir: &Path) -> Result<()> {
    let probe = dir.join(format!(".edgegrasp-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| Error::io(dir, e))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// The optional clutter-removal section of a night: its suite and baseline files.
pub struct ClearSection<'a> {
    pub suite: &'a Path,
    pub baseline: &'a Path,
}

/// `edgegrasp nightly`: evaluates the suite into `out` and gates it against
/// the baseline (or, with `write`, records the run as the new baseline);
/// with `clear`, also plays its clutter-removal rounds into `out/clear` and
/// gates GSR and DR against its own baseline the same way.
/// Exit 1 (a `Regression` error) on a significant drop or a crashed scene.
pub fn run_nightly(
    baseline: &Path,
    suite_path: &Path,
    out: &Path,
    write: bool,
    config: EvalConfig,
    clear: Option<ClearSection>,
) -> Result<()> {
    let detector = (config.method, config.external_name());
    let suite = Suite::from_file(suite_path)?;
    let clear_suite = clear
        .as_ref()
        .map(|c| Suite::from_file(c.suite))
        .transpose()?;
    // Everything that can refuse the run is checked before the first scene.
    let (baseline_dir, baseline_name) = crate::files::dir_and_name(baseline)?;
    let base = if write {
        check_writable(baseline_dir)?;
        None
    } else {
        let base = read_baseline(baseline)?;
        check_baseline(&base, baseline, &suite, suite_path)?;
        check_detector(
            (base.detector, base.detector_name.as_deref()),
            detector,
            baseline,
        )?;
        Some(base)
    };
    let clear_base = match (&clear, &clear_suite) {
        (Some(c), Some(_)) if write => {
            check_writable(crate::files::dir_and_name(c.baseline)?.0)?;
            None
        }
        (Some(c), Some(cs)) => {
            let b = read_clear_baseline(c.baseline)?;
            check_clear_baseline(&b, c.baseline, cs, detector)?;
            Some(b)
        }
        _ => None,
    };
    let mut dir = RunDir::begin(out)?;
    let evaluation = evaluate(&suite, &config)?;
    for (name, bytes) in &evaluation.files {
        dir.write(name, bytes)?;
    }
    let clearing = match &clear_suite {
        Some(cs) => {
            let c = super::clear::clear(cs, &config, &super::clear::ClearRules::default(), None)?;
            for (name, bytes) in &c.files {
                dir.write(&format!("clear/{name}"), bytes)?;
            }
            Some(c)
        }
        None => None,
    };
    if let Some(why) = config.external.as_ref().and_then(|e| e.stopped()) {
        dir.publish()?;
        return Err(Error::External(format!(
            "{why}; the run is written, neither gated nor recorded as a baseline"
        )));
    }
    let summary = &evaluation.summary;
    let Some(base) = base else {
        dir.publish()?;
        let json = evaluation
            .files
            .iter()
            .find(|(n, _)| n == "summary.json")
            .map(|(_, b)| b.clone())
            .expect("an evaluation has a summary");
        crate::files::write_files_atomically(baseline_dir, &[(baseline_name, json)])?;
        crate::outln!(
            "wrote baseline {} ({} scenes, {} candidates)",
            baseline.display(),
            summary.scenes,
            summary.candidates
        );
        if let (Some(c), Some(clearing)) = (&clear, &clearing) {
            let json = crate::files::json_file(&clearing.summary);
            let (dir, name) = crate::files::dir_and_name(c.baseline)?;
            crate::files::write_files_atomically(dir, &[(name, json)])?;
            crate::outln!(
                "wrote clutter-removal baseline {} ({} rounds, {} attempts)",
                c.baseline.display(),
                clearing.summary.rounds,
                clearing.summary.attempts
            );
        }
        return Ok(());
    };
    let mut rows = compare(&base, summary, baseline)?;
    let mut crashed = summary.crashed.clone();
    if let (Some(c), Some(b), Some(clearing)) = (&clear, &clear_base, &clearing) {
        rows.extend(compare_clear(b, &clearing.summary, c.baseline)?);
        crashed.extend(clearing.summary.crashed.iter().map(|x| Crash {
            message: format!("clutter-removal round: {}", x.message),
            ..x.clone()
        }));
    }
    verdict(dir, &rows, &crashed, baseline)
}

/// Writes `comparison.md` into the run, publishes it, and fails the night
/// (a `Regression` error) on a significant drop or a crashed scene.
fn verdict(
    mut dir: RunDir,
    rows: &[MetricComparison],
    crashed: &[Crash],
    baseline: &Path,
) -> Result<()> {
    let md = markdown(rows, crashed);
    crate::out!("{md}");
    dir.write("comparison.md", md.as_bytes())?;
    dir.write("comparison.json", &comparison_json(rows))?;
    dir.publish()?;
    let regressed: Vec<&str> = rows
        .iter()
        .filter(|r| r.regressed)
        .map(|r| r.metric.as_str())
        .collect();
    if regressed.is_empty() && crashed.is_empty() {
        crate::outln!("no significant regression against {}", baseline.display());
        return Ok(());
    }
    let mut why = Vec::new();
    if !regressed.is_empty() {
        why.push(format!("regression in {}", regressed.join(", ")));
    }
    if !crashed.is_empty() {
        why.push(format!("{} scenes crashed", crashed.len()));
    }
    Err(Error::Regression(why.join("; ")))
}

/// `edgegrasp nightly --from-run DIR`: gates a finished run of the suite
/// (a merged one, typically) against the baseline without running it
/// again; `comparison.md` is added to the run.
pub fn gate_run(baseline: &Path, suite_path: &Path, run: &Path) -> Result<()> {
    let suite = Suite::from_file(suite_path)?;
    let base = read_baseline(baseline)?;
    check_baseline(&base, baseline, &suite, suite_path)?;
    let dir = RunDir::extend(run)?;
    let summary_path = run.join("summary.json");
    let summary = read_baseline(&summary_path)?;
    if summary.suite_sha256 != suite.sha256 {
        return Err(Error::input(
            &summary_path,
            format!("is a run of other scenes than {}", suite_path.display()),
        ));
    }
    if let Some(s) = summary.shard {
        return Err(Error::input(
            &summary_path,
            format!(
                "is shard {}/{} of a run: merge the shards first",
                s.index, s.count
            ),
        ));
    }
    check_detector(
        (base.detector, base.detector_name.as_deref()),
        (summary.detector, summary.detector_name.as_deref()),
        baseline,
    )?;
    let rows = compare(&base, &summary, baseline)?;
    verdict(dir, &rows, &summary.crashed, baseline)
}
