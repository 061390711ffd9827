//! Run directories as one consistent set of files.
//!
//! A run (`eval`, `nightly`, `ablate`, `sweep`) writes into a staging folder
//! beside `--out`, writes `manifest.json` (every file's size and sha256) last,
//! and publishes the folder whole: the old `--out` is renamed aside, the
//! staging folder renamed into its place, the old one removed. A run killed at
//! any point leaves the previous complete set, or (killed between the two
//! renames) no set; never a mix. Leftovers of a killed run are removed by the
//! next run into the same `--out`. Readers of a run ([`verify`]) refuse a
//! folder whose manifest is missing or does not match its files.
//!
//! One run per `--out` at a time: an advisory lock on `.<name>.lock` beside it.

use crate::error::{Error, Result};
use crate::files::sha256_hex;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::path::{Path, PathBuf};

/// The manifest's file name.
pub const MANIFEST: &str = "manifest.json";

/// Waits this long (ms) between the two renames of a publish when set: the
/// fault-injection point of the kill tests, never set in normal use.
const PUBLISH_PAUSE_ENV: &str = "EDGEGRASP_TEST_PUBLISH_PAUSE_MS";

/// One file of a run.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestEntry {
    /// Path inside the run directory, with `/` separators.
    pub path: String,
    pub bytes: u64,
    pub sha256: String,
}

/// `manifest.json`: what a complete run directory holds.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The edgegrasp version that wrote the run.
    pub version: String,
    pub files: Vec<ManifestEntry>,
}

/// A run being written: the lock on `--out` and the staging folder.
pub struct RunDir {
    out: PathBuf,
    staging: PathBuf,
    files: Vec<ManifestEntry>,
    _lock: File,
}

/// `(parent, name)` of an output folder, as an absolute path.
fn split(out: &Path) -> Result<(PathBuf, String)> {
    let abs = std::path::absolute(out).map_err(|e| Error::io(out, e))?;
    let name = abs
        .file_name()
        .and_then(|n| n.to_str())
        .filter(|n| !n.is_empty() && *n != "." && *n != "..")
        .ok_or_else(|| Error::input(out, "--out must name a folder (not '.', '..' or '/')"))?;
    let parent = abs.parent().unwrap_or(Path::new("/")).to_path_buf();
    Ok((parent, name.to_string()))
}

fn remove_leftovers(parent: &Path, name: &str) {
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    let prefixes = [format!(".{name}.staging-"), format!(".{name}.old-")];
    for e in entries.flatten() {
        let file = e.file_name();
        let file = file.to_string_lossy();
        if prefixes.iter().any(|p| file.starts_with(p.as_str())) {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

impl RunDir {
    /// Where a run into `out` keeps its finished scenes until it publishes
    /// (`.NAME.checkpoint` beside it, under the same lock): what `--resume`
    /// picks up after a kill.
    pub fn checkpoint_dir(&self) -> PathBuf {
        let name = self
            .out
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        self.out.with_file_name(format!(".{name}.checkpoint"))
    }

    /// Locks `out`, checks that it can be written, and starts an empty
    /// staging folder beside it. `out` must be absent, empty, or an earlier
    /// run (it has a manifest), so that no user folder is ever replaced.
    pub fn begin(out: &Path) -> Result<RunDir> {
        let (parent, name) = split(out)?;
        std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
        let lock_path = parent.join(format!(".{name}.lock"));
        let lock = File::create(&lock_path).map_err(|e| Error::io(&lock_path, e))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(Error::input(
                    out,
                    "another edgegrasp run is writing this folder (locked); wait for it or choose another --out",
                ));
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(Error::io(&lock_path, e)),
        }
        if out.exists() {
            let is_dir = out.is_dir();
            let empty = is_dir
                && std::fs::read_dir(out)
                    .map(|mut d| d.next().is_none())
                    .unwrap_or(false);
            if !is_dir || !(empty || out.join(MANIFEST).is_file()) {
                return Err(Error::input(
                    out,
                    "exists and is not an edgegrasp run folder (no manifest.json); choose a new or empty --out",
                ));
            }
        }
        remove_leftovers(&parent, &name);
        let staging = parent.join(format!(".{name}.staging-{}", std::process::id()));
        std::fs::create_dir(&staging).map_err(|e| Error::io(&staging, e))?;
        Ok(RunDir {
            out: parent.join(name),
            staging,
            files: Vec::new(),
            _lock: lock,
        })
    }

    /// Like [`RunDir::begin`], with the staging folder starting as a copy of
    /// the complete run already in `out` (for `ablate` and `sweep`, which add
    /// files to a run).
    pub fn extend(out: &Path) -> Result<RunDir> {
        let mut dir = RunDir::begin(out)?;
        // verify has read and hashed every file: copy them, keep their entries.
        for entry in verify(out)?.files {
            let target = dir.staging.join(&entry.path);
            if let Some(parent) = target.parent() {
                std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
            }
            std::fs::copy(out.join(&entry.path), &target).map_err(|e| Error::io(&target, e))?;
            dir.files.push(entry);
        }
        Ok(dir)
    }

    /// Writes one file (a `/`-separated path inside the run) into staging;
    /// a second write of the same path replaces the first.
    pub fn write(&mut self, rel: &str, bytes: &[u8]) -> Result<PathBuf> {
        let path = self.staging.join(rel);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        std::fs::write(&path, bytes).map_err(|e| Error::io(&path, e))?;
        self.files.retain(|f| f.path != rel);
        self.files.push(ManifestEntry {
            path: rel.to_string(),
            bytes: bytes.len() as u64,
            sha256: sha256_hex(bytes),
        });
        Ok(self.out.join(rel))
    }

    /// Writes the manifest last and puts the staging folder in place of `out`.
    /// Returns the published files' paths.
    pub fn publish(mut self) -> Result<Vec<PathBuf>> {
        self.files.sort_by(|a, b| a.path.cmp(&b.path));
        let manifest = Manifest {
            version: env!("CARGO_PKG_VERSION").to_string(),
            files: self.files.clone(),
        };
        let json = crate::files::json_file(&manifest);
        let path = self.staging.join(MANIFEST);
        std::fs::write(&path, &json).map_err(|e| Error::io(&path, e))?;
        let old = self.staging.with_file_name(
            self.staging
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or_default()
                .replace(".staging-", ".old-"),
        );
        if self.out.exists() {
            std::fs::rename(&self.out, &old).map_err(|e| Error::io(&self.out, e))?;
        }
        if let Some(ms) = std::env::var(PUBLISH_PAUSE_ENV)
            .ok()
            .and_then(|v| v.parse().ok())
        {
            std::thread::sleep(std::time::Duration::from_millis(ms));
        }
        std::fs::rename(&self.staging, &self.out).map_err(|e| Error::io(&self.out, e))?;
        let _ = std::fs::remove_dir_all(&old);
        Ok(self
            .files
            .iter()
            .map(|f| self.out.join(&f.path))
            .chain(std::iter::once(self.out.join(MANIFEST)))
            .collect())
    }
}

impl Drop for RunDir {
    /// A run that failed before publishing leaves nothing behind.
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.staging);
    }
}

/// Reads a run folder's manifest and checks every file it lists (size and
/// sha256). A missing, unreadable or mismatching manifest is an input error.
pub fn verify(run: &Path) -> Result<Manifest> {
    let path = run.join(MANIFEST);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        Error::input(
            &path,
            format!("cannot read ({e}): not a complete edgegrasp run folder"),
        )
    })?;
    let manifest: Manifest = serde_json::from_str(&text)
        .map_err(|e| Error::input(&path, format!("not a run manifest: {e}")))?;
    for f in &manifest.files {
        if f.path
            .split('/')
            .any(|part| part == ".." || part.is_empty())
        {
            return Err(Error::input(&path, format!("bad file path '{}'", f.path)));
        }
        let file = run.join(&f.path);
        let bytes = std::fs::read(&file).map_err(|e| {
            Error::input(&path, format!("lists {} which cannot be read: {e}", f.path))
        })?;
        if bytes.len() as u64 != f.bytes || sha256_hex(&bytes) != f.sha256 {
            return Err(Error::input(
                &path,
                format!(
                    "{} does not match the manifest (changed after the run)",
                    f.path
                ),
            ));
        }
    }
    Ok(manifest)
}
