//! `edgegrasp merge`: the shards of one run (`eval --shard K/N` or `clear
//! --shard K/N`) put back together into the run folder a single run would
//! have written: `candidates.csv` (or `rounds.csv`) byte for byte,
//! `summary.json` equal but for wall timings, the report and plots
//! regenerated from the same records.

use super::run::{RunRecords, SCENE_RECORDS, Shard, run_files};
use super::summary::{SceneRecord, Summary};
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// What every shard of one run must share, as its summary.json records it.
#[derive(Clone, Debug, PartialEq)]
struct RunIdentity {
    suite: String,
    suite_sha256: String,
    version: String,
    detector: crate::baselines::DetectorKind,
    detector_config_sha256: String,
    /// The engine (eval) or the rules (clear), as JSON.
    how: String,
}

impl RunIdentity {
    /// From a summary's (suite, its sha256, version), (detector, its config's
    /// sha256) and the engine or rules.
    fn of(
        (suite, suite_sha256, version): (&str, &str, &str),
        (detector, detector_config_sha256): (crate::baselines::DetectorKind, &str),
        how: &impl serde::Serialize,
    ) -> RunIdentity {
        RunIdentity {
            suite: suite.to_string(),
            suite_sha256: suite_sha256.to_string(),
            version: version.to_string(),
            detector,
            detector_config_sha256: detector_config_sha256.to_string(),
            how: serde_json::to_string(how).expect("settings serialise"),
        }
    }
}

/// One shard folder as read: what run it is of, its records (JSON lines)
/// and its pictures (path inside the run, bytes).
struct ShardRun<R> {
    dir: PathBuf,
    identity: RunIdentity,
    shard: Shard,
    summary: R,
    records: Vec<String>,
    pictures: Vec<(String, Vec<u8>)>,
}

/// Reads a shard folder whose summary is `R` and records are in `records_file`.
fn read_shard<R: serde::de::DeserializeOwned>(
    dir: &Path,
    records_file: &str,
    identity: impl Fn(&R) -> (RunIdentity, Option<Shard>),
) -> Result<ShardRun<R>> {
    let manifest = super::rundir::verify(dir)?;
    let summary_path = dir.join("summary.json");
    let text = std::fs::read_to_string(&summary_path)
        .map_err(|e| Error::input(&summary_path, format!("cannot read: {e}")))?;
    let summary: R = crate::files::from_json(&text)
        .map_err(|e| Error::input(&summary_path, format!("not a run summary: {e}")))?;
    let (identity, shard) = identity(&summary);
    let shard = shard.ok_or_else(|| {
        Error::input(
            &summary_path,
            "not a shard's run (eval or clear --shard K/N writes those)",
        )
    })?;
    let records_path = dir.join(records_file);
    let records = std::fs::read_to_string(&records_path)
        .map_err(|e| Error::input(&records_path, format!("cannot read: {e}")))?
        .lines()
        .map(str::to_string)
        .collect();
    let mut pictures = Vec::new();
    for f in manifest
        .files
        .iter()
        .filter(|f| f.path.ends_with(".png") && !f.path.starts_with("plots/"))
    {
        let bytes =
            std::fs::read(dir.join(&f.path)).map_err(|e| Error::io(dir.join(&f.path), e))?;
        pictures.push((f.path.clone(), bytes));
    }
    Ok(ShardRun {
        dir: dir.to_path_buf(),
        identity,
        shard,
        summary,
        records,
        pictures,
    })
}

/// Checks that the shards are of one run and cover it exactly once; the
/// error names the folder and what differs, is missing or is doubled.
fn check<R>(shards: &[ShardRun<R>]) -> Result<()> {
    let Some(first) = shards.first() else {
        return Err(Error::Usage("merge needs at least one shard folder".into()));
    };
    let f = &first.identity;
    for s in &shards[1..] {
        let o = &s.identity;
        let differs = [
            ("suite content", f.suite_sha256 != o.suite_sha256),
            ("binary version", f.version != o.version),
            ("detector", f.detector != o.detector),
            (
                "detector configuration",
                f.detector_config_sha256 != o.detector_config_sha256,
            ),
            ("engine, trial time step or rules", f.how != o.how),
            ("shard count", first.shard.count != s.shard.count),
        ];
        if let Some((what, _)) = differs.iter().find(|(_, d)| *d) {
            return Err(Error::input(
                s.dir.join("summary.json"),
                format!(
                    "its {what} differs from {}'s: not shards of one run",
                    first.dir.display()
                ),
            ));
        }
    }
    let count = first.shard.count;
    let mut seen: Vec<Option<&Path>> = vec![None; count];
    for s in shards {
        if let Some(other) = seen[s.shard.index] {
            return Err(Error::input(
                s.dir.join("summary.json"),
                format!(
                    "shard {}/{count} is given twice (also {})",
                    s.shard.index,
                    other.display()
                ),
            ));
        }
        seen[s.shard.index] = Some(&s.dir);
    }
    let missing: Vec<String> = (0..count)
        .filter(|&k| seen[k].is_none())
        .map(|k| format!("{k}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(Error::Usage(format!(
            "shards missing: {} (of the run of suite '{}')",
            missing.join(", "),
            f.suite
        )));
    }
    Ok(())
}

/// Parses every shard's JSON-line records (the file named in errors).
fn records<T: serde::de::DeserializeOwned, R>(
    shards: &[ShardRun<R>],
    file: &str,
) -> Result<Vec<T>> {
    let mut out = Vec::new();
    for s in shards {
        for (k, line) in s.records.iter().enumerate() {
            out.push(
                serde_json::from_str(line)
                    .map_err(|e| Error::input(s.dir.join(file), format!("line {}: {e}", k + 1)))?,
            );
        }
    }
    Ok(out)
}

/// Every shard's crashed scenes (or rounds), by index.
fn crashed<R>(
    shards: &[ShardRun<R>],
    of: impl Fn(&R) -> &[super::summary::Crash],
) -> Vec<super::summary::Crash> {
    let mut all: Vec<_> = shards
        .iter()
        .flat_map(|s| of(&s.summary).to_vec())
        .collect();
    all.sort_by_key(|c| c.scene);
    all
}

/// The pictures of all shards, in path order, with `prefix` taken off.
fn pictures<R>(shards: &[ShardRun<R>], prefix: &str) -> Vec<(String, Vec<u8>)> {
    let mut all: Vec<(String, Vec<u8>)> = shards
        .iter()
        .flat_map(|s| s.pictures.iter().cloned())
        .filter_map(|(p, b)| p.strip_prefix(prefix).map(|n| (n.to_string(), b)))
        .collect();
    all.sort();
    all
}

/// A merged run: its files and a line saying what it holds.
pub struct Merged {
    pub files: Vec<(String, Vec<u8>)>,
    pub description: String,
}

/// The merged run's files from its shard folders: `eval` shards (with
/// `scenes.jsonl`) or `clear` shards (with `rounds.jsonl`).
pub fn merge(dirs: &[PathBuf]) -> Result<Merged> {
    let clear = dirs
        .first()
        .is_some_and(|d| d.join(super::clear::ROUND_RECORDS).is_file());
    if clear {
        merge_clear(dirs)
    } else {
        merge_eval(dirs)
    }
}

fn merge_clear(dirs: &[PathBuf]) -> Result<Merged> {
    use super::clear::{ClearMeta, ClearSummary, ROUND_RECORDS, Round, clear_files};
    let shards = dirs
        .iter()
        .map(|d| {
            read_shard(d, ROUND_RECORDS, |s: &ClearSummary| {
                (
                    RunIdentity::of(
                        (&s.suite, &s.suite_sha256, &s.version),
                        (s.detector, &s.detector_config_sha256),
                        &s.rules,
                    ),
                    s.shard,
                )
            })
        })
        .collect::<Result<Vec<_>>>()?;
    check(&shards)?;
    let mut rounds: Vec<Round> = records(&shards, ROUND_RECORDS)?;
    rounds.sort_by_key(|r| r.index);
    let first = &shards[0].summary;
    let meta = ClearMeta {
        suite: first.suite.clone(),
        suite_sha256: first.suite_sha256.clone(),
        detector: first.detector,
        detector_config_sha256: first.detector_config_sha256.clone(),
        detector_name: first.detector_name.clone(),
        rules: first.rules.clone(),
    };
    let crashed = crashed(&shards, |s| &s.crashed);
    let strips = pictures(&shards, "rounds/");
    let c = clear_files(&meta, None, rounds, crashed, strips)?;
    Ok(Merged {
        description: format!(
            "merged {} clear shards: {} rounds, {} attempts",
            dirs.len(),
            c.summary.rounds,
            c.summary.attempts
        ),
        files: c.files,
    })
}

fn merge_eval(dirs: &[PathBuf]) -> Result<Merged> {
    let shards = dirs
        .iter()
        .map(|d| {
            read_shard(d, SCENE_RECORDS, |s: &Summary| {
                (
                    RunIdentity::of(
                        (&s.suite, &s.suite_sha256, &s.version),
                        (s.detector, &s.detector_config_sha256),
                        &(s.engine, s.trial_timestep_s),
                    ),
                    s.shard,
                )
            })
        })
        .collect::<Result<Vec<_>>>()?;
    check(&shards)?;
    let mut scene_records: Vec<SceneRecord> = records(&shards, SCENE_RECORDS)?;
    scene_records.sort_by_key(|r| r.index);
    let first = &shards[0].summary;
    let crashed = crashed(&shards, |s| &s.crashed);
    let e = run_files(RunRecords {
        suite: first.suite.clone(),
        suite_sha256: first.suite_sha256.clone(),
        detector: first.detector,
        detector_config_sha256: first.detector_config_sha256.clone(),
        detector_name: first.detector_name.clone(),
        engine: first.engine,
        trial_timestep_s: first.trial_timestep_s,
        shard: None,
        records: scene_records,
        crashed,
        pictures: pictures(&shards, "scenes/"),
    })?;
    Ok(Merged {
        description: format!(
            "merged {} shards: {} scenes, {} candidates",
            dirs.len(),
            e.summary.scenes,
            e.summary.candidates
        ),
        files: e.files,
    })
}
