//! Grasps a detector computed elsewhere (`eval --grasps FILE`): one reply a
//! line, as the protocol's, for the frames `edgegrasp export` wrote.

use super::{Answer, ExternalGrasp, HandSize, PROTOCOL_VERSION, Request, parse_reply};
use crate::error::{Error, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Every frame's answer in a grasps file.
#[derive(Clone, Debug)]
pub struct GraspFile {
    pub path: PathBuf,
    /// sha256 of the file: what the run's detector configuration hash is.
    pub sha256: String,
    frames: BTreeMap<u64, std::result::Result<Vec<ExternalGrasp>, String>>,
}

impl GraspFile {
    /// Reads a grasps file. A line that is not a reply naming its frame, or a
    /// frame given twice, is an input error (the file is the user's to fix); a
    /// reply whose grasps are malformed, or that reports an error, is that
    /// frame's error, as it would be through the protocol.
    pub fn read(path: &Path) -> Result<GraspFile> {
        let bytes =
            std::fs::read(path).map_err(|e| Error::input(path, format!("cannot read: {e}")))?;
        let text =
            std::str::from_utf8(&bytes).map_err(|_| Error::input(path, "is not UTF-8 text"))?;
        let mut frames = BTreeMap::new();
        for (n, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let frame: u64 = serde_json::from_str::<serde_json::Value>(line)
                .ok()
                .and_then(|v| v.get("frame").and_then(|f| f.as_u64()))
                .ok_or_else(|| {
                    Error::input(
                        path,
                        format!("line {}: not a JSON reply with a \"frame\" number", n + 1),
                    )
                })?;
            let Answer::Frame(answer) = parse_reply(line, frame) else {
                unreachable!("the line names the frame it is read for");
            };
            if frames.insert(frame, answer).is_some() {
                return Err(Error::input(
                    path,
                    format!("line {}: frame {frame} is given twice", n + 1),
                ));
            }
        }
        Ok(GraspFile {
            path: path.to_path_buf(),
            sha256: crate::files::sha256_hex(&bytes),
            frames,
        })
    }

    /// The grasps of `frame`, or why there are none.
    pub fn grasps(&self, frame: u64) -> std::result::Result<Vec<ExternalGrasp>, String> {
        self.frames.get(&frame).cloned().unwrap_or_else(|| {
            Err(format!(
                "{} has no line for frame {frame}",
                self.path.display()
            ))
        })
    }
}

/// The request line (with its newline) for an exported frame in `folder`:
/// its files' paths are inside it.
pub fn request_line(frame: u64, folder: &Path, hand: HandSize) -> String {
    let paths = ["color.png", "depth.png", "depth.npy", "camera.json"].map(|f| folder.join(f));
    let request = Request {
        version: PROTOCOL_VERSION,
        frame,
        color: &paths[0],
        depth_png: &paths[1],
        depth_npy: &paths[2],
        camera: &paths[3],
        gripper: hand,
    };
    serde_json::to_string(&request).expect("requests serialise") + "\n"
}
