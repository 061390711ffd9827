//! A run's checkpoint: every finished scene's record and pictures, kept
//! beside `--out` until the run publishes, so that `eval --resume` after a
//! kill runs only the scenes that had not finished and writes the files an
//! uninterrupted run writes (scenes are pure functions of the suite, the
//! index and the configuration).
//!
//! Layout: `run.json` (what run it belongs to), then per finished scene its
//! pictures and, last and renamed into place, `scene_N.json`: a scene
//! counts as finished once its JSON is there.

use super::run::{SceneResult, Shard};
use super::summary::SceneRecord;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What a checkpoint belongs to: a resumed run must be the same run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunKey {
    pub suite_sha256: String,
    pub version: String,
    pub config_sha256: String,
    pub shard: Option<Shard>,
}

/// One finished scene as checkpointed.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Finished {
    record: SceneRecord,
    capped: bool,
    pictures: Vec<String>,
}

/// A checkpoint folder in use.
pub struct Checkpoint {
    dir: PathBuf,
}

/// Kills the process after this many checkpointed scenes when set: the
/// fault-injection point of the resume test, never set in normal use.
const ABORT_ENV: &str = "EDGEGRASP_TEST_ABORT_AFTER_SCENES";

fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

impl Checkpoint {
    /// Opens the checkpoint at `dir` for the run `key`: with `resume`, the
    /// scenes an earlier run of the same key finished (a checkpoint of
    /// another run is an input error); without, a fresh one.
    pub fn open(
        dir: PathBuf,
        key: &RunKey,
        resume: bool,
    ) -> Result<(Checkpoint, BTreeMap<usize, SceneResult>)> {
        let key_path = dir.join("run.json");
        let mut done = BTreeMap::new();
        if resume && key_path.is_file() {
            let text = std::fs::read_to_string(&key_path).map_err(|e| Error::io(&key_path, e))?;
            let found: RunKey = serde_json::from_str(&text)
                .map_err(|e| Error::input(&key_path, format!("not a checkpoint: {e}")))?;
            if found != *key {
                return Err(Error::input(
                    &key_path,
                    "the checkpoint is of another run (suite, binary, configuration or shard differ); run without --resume",
                ));
            }
            for entry in std::fs::read_dir(&dir)
                .map_err(|e| Error::io(&dir, e))?
                .flatten()
            {
                let name = entry.file_name().to_string_lossy().into_owned();
                let Some(index) = name
                    .strip_prefix("scene_")
                    .and_then(|n| n.strip_suffix(".json"))
                    .and_then(|n| n.parse::<usize>().ok())
                else {
                    continue;
                };
                let path = entry.path();
                let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
                let f: Finished = serde_json::from_str(&text)
                    .map_err(|e| Error::input(&path, format!("not a checkpointed scene: {e}")))?;
                let mut pictures = Vec::new();
                for p in f.pictures {
                    let file = dir.join(&p);
                    pictures.push((p, std::fs::read(&file).map_err(|e| Error::io(&file, e))?));
                }
                done.insert(
                    index,
                    SceneResult {
                        record: f.record,
                        capped: f.capped,
                        pictures,
                    },
                );
            }
        } else {
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
            let json = serde_json::to_vec_pretty(key).expect("keys serialise");
            write_atomically(&key_path, &json)?;
        }
        Ok((Checkpoint { dir }, done))
    }

    /// Records a finished scene (the `count`-th this process finished).
    pub fn save(&self, scene: &SceneResult, count: usize) -> Result<()> {
        for (name, png) in &scene.pictures {
            write_atomically(&self.dir.join(name), png)?;
        }
        let f = Finished {
            record: scene.record.clone(),
            capped: scene.capped,
            pictures: scene.pictures.iter().map(|(n, _)| n.clone()).collect(),
        };
        let json = serde_json::to_vec(&f).expect("records serialise");
        write_atomically(
            &self.dir.join(format!("scene_{}.json", scene.record.index)),
            &json,
        )?;
        if std::env::var(ABORT_ENV)
            .ok()
            .and_then(|v| v.parse::<usize>().ok())
            .is_some_and(|n| count >= n)
        {
            std::process::exit(9);
        }
        Ok(())
    }

    /// The run published: the checkpoint goes.
    pub fn finish(self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
