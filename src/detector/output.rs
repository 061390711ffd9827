//! The detector's files: `handles.json` (every hypothesis, the valid handles
//! first by rank, each with its `stage`) and `timings.json`.

use super::Detection;
use crate::error::Result;
use serde::Serialize;

#[derive(Serialize)]
struct TimingsFile<'a> {
    #[serde(flatten)]
    timings: &'a super::Timings,
    valid_points: usize,
    segments: usize,
    hypotheses: usize,
    handles: usize,
}

/// `handles.json` bytes: a JSON array of candidates, ranked handles first.
pub fn handles_json(detection: &Detection) -> Vec<u8> {
    serde_json::to_vec_pretty(&detection.candidates).expect("candidates serialise")
}

/// `timings.json` bytes: milliseconds per stage, `total_ms`, and the counts behind them.
pub fn timings_json(detection: &Detection) -> Vec<u8> {
    let file = TimingsFile {
        timings: &detection.timings,
        valid_points: detection.valid_points,
        segments: detection.segmentation.segments.len(),
        hypotheses: detection.candidates.len(),
        handles: detection.handles().count(),
    };
    serde_json::to_vec_pretty(&file).expect("timings serialise")
}

/// Reads back a `handles.json`.
pub fn read_handles(path: &std::path::Path) -> Result<Vec<super::Candidate>> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| crate::Error::input(path, format!("cannot read: {e}")))?;
    serde_json::from_str(&text)
        .map_err(|e| crate::Error::input(path, format!("not a handles file: {e}")))
}
