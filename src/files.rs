//! File helpers every module uses: writes that a reader never sees half
//! done, and content hashes.

use crate::error::{Error, Result};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// Parses JSON; an error names the key it is at (`camera.fovy_deg: invalid
/// type: null, expected f64 at line 1 column 26`).
pub fn from_json<T: serde::de::DeserializeOwned>(text: &str) -> std::result::Result<T, String> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        if path == "." {
            e.into_inner().to_string()
        } else {
            format!("{path}: {}", e.into_inner())
        }
    })
}

/// The folder (`.` for a bare name) and the file name of a path to a file.
pub fn dir_and_name(path: &Path) -> Result<(&Path, &str)> {
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| Error::input(path, "must name a file"))?;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    Ok((dir, name))
}

/// Rows as CSV with a header from their field names.
pub fn csv_rows<T: serde::Serialize>(rows: impl IntoIterator<Item = T>) -> Result<Vec<u8>> {
    let output = |e: csv::Error| Error::Output(format!("CSV: {e}"));
    let mut csv = csv::Writer::from_writer(Vec::new());
    for r in rows {
        csv.serialize(r).map_err(output)?;
    }
    csv.into_inner()
        .map_err(|e| Error::Output(format!("CSV: {e}")))
}

/// A JSON file's bytes: pretty-printed, ending in a newline.
pub fn json_file<T: serde::Serialize + ?Sized>(value: &T) -> Vec<u8> {
    let mut json = serde_json::to_vec_pretty(value).expect("edgegrasp's records serialise");
    json.push(b'\n');
    json
}

/// Items as JSON lines, one object a line.
pub fn json_lines<T: serde::Serialize>(items: &[T]) -> Vec<u8> {
    let mut lines = Vec::new();
    for item in items {
        lines.extend(serde_json::to_vec(item).expect("records serialise"));
        lines.push(b'\n');
    }
    lines
}

/// The lowercase hex sha256 of some bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Writes a set of files so that a reader never sees half of them: each goes
/// to a hidden temporary name first and all are renamed once all are written.
pub fn write_files_atomically(dir: &Path, files: &[(&str, Vec<u8>)]) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut staged = Vec::new();
    let cleanup = |staged: &[(PathBuf, PathBuf)]| {
        for (tmp, _) in staged {
            let _ = std::fs::remove_file(tmp);
        }
    };
    for (name, bytes) in files {
        let target = dir.join(name);
        let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
        if let Err(e) = std::fs::write(&tmp, bytes) {
            cleanup(&staged);
            let _ = std::fs::remove_file(&tmp);
            return Err(Error::io(&tmp, e));
        }
        staged.push((tmp, target));
    }
    for (tmp, target) in &staged {
        std::fs::rename(tmp, target).map_err(|e| Error::io(target, e))?;
    }
    Ok(staged.into_iter().map(|(_, target)| target).collect())
}
