//! `Frame`: what an RGB-D sensor gives the detector, and its files on disk.

use super::camera::{CameraFile, Intrinsics};
use crate::error::{Error, Result};
use image::{ExtendedColorType, ImageEncoder, codecs::png::PngEncoder};
use nalgebra::Isometry3;
use std::path::{Path, PathBuf};

/// Millimetres: the unit of `depth.png`.
pub const DEPTH_SCALE_MM: f64 = 0.001;

/// One RGB-D frame, rows top to bottom, colour registered to depth.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// RGB8, `3 * width * height` bytes.
    pub color: Vec<u8>,
    /// z in the OpenCV camera frame (m); NaN = no reading.
    pub depth: Vec<f32>,
    pub intrinsics: Intrinsics,
    /// Where the camera is, when known (simulated frames).
    pub world_from_camera: Option<Isometry3<f64>>,
    /// The support plane camera.json names, when it does: (n, d) with n a
    /// unit normal facing the camera, n . p + d = 0 in the camera frame.
    pub support_plane: Option<[f64; 4]>,
}

impl Frame {
    pub fn width(&self) -> u32 {
        self.intrinsics.width
    }
    pub fn height(&self) -> u32 {
        self.intrinsics.height
    }

    /// Depth at pixel (u, v) in metres, None where there is no reading.
    pub fn depth_at(&self, u: u32, v: u32) -> Option<f32> {
        let d = self.depth[(v * self.width() + u) as usize];
        d.is_finite().then_some(d)
    }

    /// Colour at pixel (u, v).
    pub fn color_at(&self, u: u32, v: u32) -> [u8; 3] {
        let i = 3 * (v * self.width() + u) as usize;
        [self.color[i], self.color[i + 1], self.color[i + 2]]
    }

    /// `camera.json` contents for this frame.
    pub fn camera_file(&self) -> CameraFile {
        let k = &self.intrinsics;
        CameraFile {
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            width: k.width,
            height: k.height,
            depth_scale: Some(DEPTH_SCALE_MM),
            world_from_camera: self
                .world_from_camera
                .as_ref()
                .map(crate::geometry::to_row_major_4x4),
            support_plane: self.support_plane,
        }
    }
}

/// Depth in metres to uint16 millimetres; 0 = no reading (also beyond 65.5 m).
pub fn depth_to_mm(depth: &[f32]) -> Vec<u16> {
    depth
        .iter()
        .map(|&d| {
            let mm = (d as f64 / DEPTH_SCALE_MM).round();
            if d.is_finite() && mm >= 1.0 && mm <= u16::MAX as f64 {
                mm as u16
            } else {
                0
            }
        })
        .collect()
}

/// PNG bytes of an RGB8 image.
pub fn encode_rgb_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>> {
    encode_png(rgb, width, height, ExtendedColorType::Rgb8)
}

/// `.npy` bytes (format 1.0) of a float32 depth image in metres, shape
/// (height, width), NaN where there is no reading: the depth exactly as the
/// detector saw it, where `depth.png` rounds to millimetres.
pub fn encode_depth_npy(depth: &[f32], width: u32, height: u32) -> Vec<u8> {
    let dict =
        format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({height}, {width}), }}");
    // Magic (6) + version (2) + header length (2) + dict, padded with spaces
    // and a newline to a multiple of 64 bytes.
    let unpadded = 10 + dict.len() + 1;
    let header = format!(
        "{dict}{}\n",
        " ".repeat(unpadded.div_ceil(64) * 64 - unpadded)
    );
    let mut out = Vec::with_capacity(10 + header.len() + 4 * depth.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for d in depth {
        out.extend_from_slice(&d.to_le_bytes());
    }
    out
}

/// PNG bytes of a 16-bit grey image.
pub fn encode_u16_png(values: &[u16], width: u32, height: u32) -> Result<Vec<u8>> {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_ne_bytes()).collect();
    encode_png(&bytes, width, height, ExtendedColorType::L16)
}

fn encode_png(bytes: &[u8], width: u32, height: u32, kind: ExtendedColorType) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    PngEncoder::new(&mut out)
        .write_image(bytes, width, height, kind)
        .map_err(|e| Error::Output(format!("PNG encoding failed: {e}")))?;
    Ok(out)
}

/// `color.png`, `depth.png` (uint16 mm) and `camera.json` of a frame.
fn image_files(frame: &Frame) -> Result<Vec<(&'static str, Vec<u8>)>> {
    let (w, h) = (frame.width(), frame.height());
    let camera = serde_json::to_vec_pretty(&frame.camera_file()).expect("camera.json serialises");
    Ok(vec![
        ("color.png", encode_rgb_png(&frame.color, w, h)?),
        (
            "depth.png",
            encode_u16_png(&depth_to_mm(&frame.depth), w, h)?,
        ),
        ("camera.json", camera),
    ])
}

/// A detector's inputs as files: [`image_files`] and `depth.npy` (float32
/// m, unrounded: what the detector sees, where `depth.png` rounds to mm).
pub fn frame_files(frame: &Frame) -> Result<Vec<(&'static str, Vec<u8>)>> {
    let mut files = image_files(frame)?;
    files.push((
        "depth.npy",
        encode_depth_npy(&frame.depth, frame.width(), frame.height()),
    ));
    Ok(files)
}

/// Writes `color.png`, `depth.png` (uint16 mm) and `camera.json` of a frame,
/// plus any extra files, into `dir`.
pub fn write_frame(dir: &Path, frame: &Frame, extra: Vec<(&str, Vec<u8>)>) -> Result<Vec<PathBuf>> {
    let mut files = image_files(frame)?;
    files.extend(extra);
    crate::files::write_files_atomically(dir, &files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_npy_reads_back_exactly() {
        let depth = [0.5f32, 1.234_567, f32::NAN, 2.0, 0.25, 3.5];
        let bytes = encode_depth_npy(&depth, 3, 2);
        assert_eq!((bytes.len() - 4 * depth.len()) % 64, 0);
        let back = crate::sensor::read::depth_from_npy(Path::new("t.npy"), &bytes).unwrap();
        assert_eq!((back.width, back.height), (3, 2));
        for (a, b) in depth.iter().zip(&back.pixels) {
            assert!(
                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                "{a} {b}"
            );
        }
    }

    #[test]
    fn depth_to_mm_rounds_and_marks_missing() {
        let mm = depth_to_mm(&[1.2344, 1.2346, f32::NAN, 0.0, 70.0, -1.0]);
        assert_eq!(mm, vec![1234, 1235, 0, 0, 0, 0]);
    }
}
