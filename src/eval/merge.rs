//! `edgegrasp merge`: the shards of one run (`eval --shard K/N`) put back
//! together into the run folder a single `eval` would have written:
//! `candidates.csv` byte for byte, `summary.json` equal but for wall
//! timings, the report and plots regenerated from the same records.

use super::run::{Evaluation, RunRecords, SCENE_RECORDS, Shard, run_files};
use super::summary::{SceneRecord, Summary};
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// One shard folder as read: its summary, records and pictures.
struct ShardRun {
    dir: PathBuf,
    summary: Summary,
    shard: Shard,
    records: Vec<SceneRecord>,
    pictures: Vec<(String, Vec<u8>)>,
}

fn read_shard(dir: &Path) -> Result<ShardRun> {
    let manifest = super::rundir::verify(dir)?;
    let summary_path = dir.join("summary.json");
    let summary = super::nightly::read_baseline(&summary_path)?;
    let shard = summary.shard.ok_or_else(|| {
        Error::input(
            &summary_path,
            "not a shard's run (eval --shard K/N writes those)",
        )
    })?;
    let records_path = dir.join(SCENE_RECORDS);
    let text = std::fs::read_to_string(&records_path)
        .map_err(|e| Error::input(&records_path, format!("cannot read: {e}")))?;
    let records = text
        .lines()
        .enumerate()
        .map(|(k, line)| {
            serde_json::from_str::<SceneRecord>(line)
                .map_err(|e| Error::input(&records_path, format!("line {}: {e}", k + 1)))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut pictures = Vec::new();
    for f in manifest
        .files
        .iter()
        .filter(|f| f.path.starts_with("scenes/"))
    {
        let bytes =
            std::fs::read(dir.join(&f.path)).map_err(|e| Error::io(dir.join(&f.path), e))?;
        pictures.push((f.path["scenes/".len()..].to_string(), bytes));
    }
    Ok(ShardRun {
        dir: dir.to_path_buf(),
        summary,
        shard,
        records,
        pictures,
    })
}

/// Checks that the shards are of one run and cover it exactly once; the
/// error names the folder and what differs, is missing or is doubled.
fn check(shards: &[ShardRun]) -> Result<()> {
    let Some(first) = shards.first() else {
        return Err(Error::Usage("merge needs at least one shard folder".into()));
    };
    let f = &first.summary;
    for s in &shards[1..] {
        let o = &s.summary;
        let differs = [
            ("suite content", f.suite_sha256 != o.suite_sha256),
            ("binary version", f.version != o.version),
            ("detector", f.detector != o.detector),
            (
                "detector configuration",
                f.detector_config_sha256 != o.detector_config_sha256,
            ),
            ("engine", f.engine != o.engine),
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

/// The merged run's files from its shard folders.
pub fn merge(dirs: &[PathBuf]) -> Result<Evaluation> {
    let shards = dirs
        .iter()
        .map(|d| read_shard(d))
        .collect::<Result<Vec<_>>>()?;
    check(&shards)?;
    let first = &shards[0].summary;
    let (suite, suite_sha256) = (first.suite.clone(), first.suite_sha256.clone());
    let (detector, detector_config_sha256, engine) = (
        first.detector,
        first.detector_config_sha256.clone(),
        first.engine,
    );
    let mut records = Vec::new();
    let mut crashed = Vec::new();
    let mut pictures = Vec::new();
    for s in shards {
        records.extend(s.records);
        crashed.extend(s.summary.crashed);
        pictures.extend(s.pictures);
    }
    records.sort_by_key(|r| r.index);
    crashed.sort_by_key(|c| c.scene);
    pictures.sort();
    run_files(RunRecords {
        suite,
        suite_sha256,
        detector,
        detector_config_sha256,
        engine,
        shard: None,
        records,
        crashed,
        pictures,
    })
}
