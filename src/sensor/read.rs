//! Frame readers: colour PNG, depth PNG / NPY, organized PCD, `camera.json`.
//! Every malformed input is an `Error::Input` naming the file, never a panic.

use super::camera::{CameraFile, Intrinsics};
use super::frame::{DEPTH_SCALE_MM, Frame};
use crate::error::{Error, Result};
use std::path::Path;

/// A decoded image: width, height and row-major pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct Raster<T> {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<T>,
}

/// The largest frame accepted, checked on the file's header before any
/// pixel is decoded: 4096 x 4096 pixels (16.8 Mpx, four times a 4K sensor).
pub const MAX_PIXELS: u64 = 4096 * 4096;

fn check_size(path: &Path, width: u64, height: u64) -> Result<()> {
    if width == 0 || height == 0 || width.saturating_mul(height) > MAX_PIXELS {
        return Err(Error::input(
            path,
            format!("image size {width}x{height} is empty or above the {MAX_PIXELS}-pixel limit"),
        ));
    }
    Ok(())
}

fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::input(path, format!("cannot read: {e}")))
}

/// Decodes a PNG after checking the size its header declares.
fn decode_png(path: &Path, bytes: &[u8]) -> Result<image::DynamicImage> {
    use image::ImageDecoder;
    let bad = |e: image::ImageError| Error::input(path, format!("not a readable PNG: {e}"));
    // The size from IHDR, the first chunk, before the decoder reads further.
    if bytes.len() >= 24 && bytes.starts_with(b"\x89PNG\r\n\x1a\n") && &bytes[12..16] == b"IHDR" {
        let be = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap()) as u64;
        check_size(path, be(16), be(20))?;
    }
    let decoder = image::codecs::png::PngDecoder::new(std::io::Cursor::new(bytes)).map_err(bad)?;
    let (w, h) = decoder.dimensions();
    check_size(path, w as u64, h as u64)?;
    image::DynamicImage::from_decoder(decoder).map_err(bad)
}

/// Colour image as RGB8: RGB, RGBA (alpha dropped) and grey are accepted.
pub fn read_color(path: &Path) -> Result<Raster<u8>> {
    color_from_png(path, &read_bytes(path)?)
}

/// [`read_color`] on bytes already read; `path` names the source in errors.
pub fn color_from_png(path: &Path, bytes: &[u8]) -> Result<Raster<u8>> {
    let rgb = decode_png(path, bytes)?.into_rgb8();
    Ok(Raster {
        width: rgb.width(),
        height: rgb.height(),
        pixels: rgb.into_raw(),
    })
}

/// Depth PNG (16-bit grey) in metres: value * `depth_scale`; 0 = no reading (NaN).
pub fn read_depth_png(path: &Path, depth_scale: f64) -> Result<Raster<f32>> {
    depth_from_png(path, &read_bytes(path)?, depth_scale)
}

/// [`read_depth_png`] on bytes already read.
pub fn depth_from_png(path: &Path, bytes: &[u8], depth_scale: f64) -> Result<Raster<f32>> {
    let img = decode_png(path, bytes)?;
    let image::DynamicImage::ImageLuma16(grey) = img else {
        return Err(Error::input(
            path,
            format!("depth PNG must be 16-bit grey, found {:?}", img.color()),
        ));
    };
    let pixels = grey
        .as_raw()
        .iter()
        .map(|&v| {
            if v == 0 {
                f32::NAN
            } else {
                (v as f64 * depth_scale) as f32
            }
        })
        .collect();
    Ok(Raster {
        width: grey.width(),
        height: grey.height(),
        pixels,
    })
}

/// Depth `.npy`: float32 metres or uint16 millimetres, shape (H, W) or (H, W, 1).
/// Non-finite and non-positive values mean no reading.
pub fn read_depth_npy(path: &Path) -> Result<Raster<f32>> {
    depth_from_npy(path, &read_bytes(path)?)
}

/// [`read_depth_npy`] on bytes already read.
pub fn depth_from_npy(path: &Path, bytes: &[u8]) -> Result<Raster<f32>> {
    let bad = |m: String| Error::input(path, m);
    let npy = npyz::NpyFile::new(bytes).map_err(|e| bad(format!("not a .npy file: {e}")))?;
    let shape = npy.shape().to_vec();
    let (h, w) = match shape.as_slice() {
        [h, w] | [h, w, 1] => (*h, *w),
        other => {
            return Err(bad(format!(
                "depth array must have shape (H, W) or (H, W, 1), found {other:?}"
            )));
        }
    };
    check_size(path, w, h)?;
    if npy.order() != npyz::Order::C {
        return Err(bad(
            "Fortran-ordered arrays are not supported; save with C order".into(),
        ));
    }
    let type_str = npy.dtype().descr();
    let pixels: Vec<f32> = if type_str.contains("f4") {
        let values: Vec<f32> = npy
            .into_vec()
            .map_err(|e| bad(format!("corrupt float32 data: {e}")))?;
        values
            .into_iter()
            .map(|v| {
                if v.is_finite() && v > 0.0 {
                    v
                } else {
                    f32::NAN
                }
            })
            .collect()
    } else if type_str.contains("u2") {
        let values: Vec<u16> = npy
            .into_vec()
            .map_err(|e| bad(format!("corrupt uint16 data: {e}")))?;
        values
            .into_iter()
            .map(|v| {
                if v == 0 {
                    f32::NAN
                } else {
                    (v as f64 * DEPTH_SCALE_MM) as f32
                }
            })
            .collect()
    } else {
        return Err(bad(format!(
            "depth dtype must be float32 (m) or uint16 (mm), found {type_str}"
        )));
    };
    if pixels.len() as u64 != w * h {
        return Err(bad(format!("{} values for shape {h}x{w}", pixels.len())));
    }
    Ok(Raster {
        width: w as u32,
        height: h as u32,
        pixels,
    })
}

/// `camera.json` with our keys (`fx fy cx cy width height`), or the
/// keys of the UCN dataset (`x_offset y_offset img_width img_height`).
pub fn read_camera(path: &Path) -> Result<CameraFile> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::input(path, format!("cannot read: {e}")))?;
    camera_from_json(path, &text)
}

/// [`read_camera`] on text already read.
pub fn camera_from_json(path: &Path, text: &str) -> Result<CameraFile> {
    let value: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| Error::input(path, format!("not valid JSON: {e}")))?;
    let get = |keys: &[&str]| {
        keys.iter()
            .find_map(|k| value.get(*k).and_then(|v| v.as_f64()))
    };
    let need = |keys: &[&str]| {
        get(keys).ok_or_else(|| Error::input(path, format!("missing number '{}'", keys[0])))
    };
    // Image sizes are whole pixel counts: 640.5 or -1 is an error, not a cast.
    let pixels = |keys: &[&str]| -> Result<u32> {
        let v = need(keys)?;
        if v.fract() != 0.0 || !(1.0..=MAX_PIXELS as f64).contains(&v) {
            return Err(Error::input(
                path,
                format!("'{}' must be a whole number of pixels, got {v}", keys[0]),
            ));
        }
        Ok(v as u32)
    };
    let camera = CameraFile {
        fx: need(&["fx"])?,
        fy: need(&["fy"])?,
        cx: need(&["cx", "x_offset"])?,
        cy: need(&["cy", "y_offset"])?,
        width: pixels(&["width", "img_width"])?,
        height: pixels(&["height", "img_height"])?,
        depth_scale: get(&["depth_scale"]),
        world_from_camera: match value.get("world_from_camera") {
            None => None,
            Some(v) => Some(serde_json::from_value(v.clone()).map_err(|_| {
                Error::input(path, "world_from_camera must be a 4x4 array of numbers")
            })?),
        },
        support_plane: match value.get("support_plane") {
            None => None,
            Some(v) => Some(serde_json::from_value(v.clone()).map_err(|_| {
                Error::input(path, "support_plane must be 4 numbers (nx, ny, nz, d)")
            })?),
        },
    };
    validate_camera(&camera).map_err(|m| Error::input(path, m))?;
    Ok(camera)
}

fn validate_camera(c: &CameraFile) -> Result<(), String> {
    for (name, f) in [("fx", c.fx), ("fy", c.fy)] {
        if !(f.is_finite() && f > 0.0) {
            return Err(format!(
                "focal length {name} must be finite and positive, got {f}"
            ));
        }
    }
    if !(c.cx.is_finite() && c.cy.is_finite()) {
        return Err("principal point must be finite".into());
    }
    if c.width == 0 || c.height == 0 || c.width as u64 * c.height as u64 > MAX_PIXELS {
        return Err(format!(
            "width x height must be 1 to {MAX_PIXELS} pixels, got {}x{}",
            c.width, c.height
        ));
    }
    if let Some(s) = c.depth_scale
        && !(s.is_finite() && s > 0.0)
    {
        return Err(format!("depth_scale must be positive, got {s}"));
    }
    if let Some(p) = c.support_plane
        && support_plane(p).is_none()
    {
        return Err(format!(
            "support_plane {p:?}: the normal must be finite and non-zero and the plane must not pass through the camera"
        ));
    }
    Ok(())
}

/// A plane (nx, ny, nz, d) with a unit normal facing the camera (d > 0: the
/// camera at the origin is on its positive side); None for a zero or
/// non-finite normal or a plane through the camera.
pub fn support_plane(p: [f64; 4]) -> Option<[f64; 4]> {
    let n = nalgebra::Vector3::new(p[0], p[1], p[2]).norm();
    if !(p.iter().all(|v| v.is_finite()) && n > 1e-9 && (p[3] / n).abs() > 1e-6) {
        return None;
    }
    let s = p[3].signum() / n;
    Some(p.map(|v| v * s))
}

/// Assembles a frame from separately read parts, checking they agree.
pub fn assemble_frame(
    color: Raster<u8>,
    depth: Raster<f32>,
    camera: &CameraFile,
    depth_path: &Path,
    color_path: &Path,
) -> Result<Frame> {
    if (color.width, color.height) != (depth.width, depth.height) {
        return Err(Error::input(
            depth_path,
            format!(
                "depth is {}x{} but the colour image {} is {}x{}",
                depth.width,
                depth.height,
                color_path.display(),
                color.width,
                color.height
            ),
        ));
    }
    if (camera.width, camera.height) != (depth.width, depth.height) {
        return Err(Error::input(
            depth_path,
            format!(
                "depth is {}x{} but the camera is {}x{}",
                depth.width, depth.height, camera.width, camera.height
            ),
        ));
    }
    if !depth.pixels.iter().any(|d| d.is_finite()) {
        return Err(Error::input(depth_path, "depth has no valid reading"));
    }
    let intrinsics = Intrinsics::from(camera);
    let world_from_camera = camera.world_from_camera.map(|m| {
        let m = nalgebra::Matrix4::from_fn(|r, c| m[r][c]);
        let rotation = nalgebra::Rotation3::from_matrix(&m.fixed_view::<3, 3>(0, 0).into_owned());
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
            nalgebra::UnitQuaternion::from_rotation_matrix(&rotation),
        )
    });
    Ok(Frame {
        color: color.pixels,
        depth: depth.pixels,
        intrinsics,
        world_from_camera,
        support_plane: camera.support_plane.and_then(support_plane),
    })
}

/// Reads colour + depth (PNG or `.npy`, by extension) + `camera.json`.
/// `depth_scale` overrides the camera file's (default 0.001: millimetres).
pub fn read_frame(
    color: &Path,
    depth: &Path,
    camera: &Path,
    depth_scale: Option<f64>,
) -> Result<Frame> {
    let cam = read_camera(camera)?;
    let scale = depth_scale.or(cam.depth_scale).unwrap_or(DEPTH_SCALE_MM);
    if !(scale.is_finite() && scale > 0.0) {
        return Err(Error::Usage(format!(
            "depth scale must be positive, got {scale}"
        )));
    }
    let is_npy = depth
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    let depth_raster = if is_npy {
        read_depth_npy(depth)?
    } else {
        read_depth_png(depth, scale)?
    };
    assemble_frame(read_color(color)?, depth_raster, &cam, depth, color)
}

/// An organized PCD (fields `x y z` and `rgb` or `rgba`; `ascii`, `binary` or
/// `binary_compressed`) as a frame. Without intrinsics, they are fitted to the
/// cloud: u = fx x / z + cx and v = fy y / z + cy, by least squares.
pub fn read_pcd(path: &Path, intrinsics: Option<Intrinsics>) -> Result<Frame> {
    let bad = |m: String| Error::input(path, m);
    let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    read_pcd_bytes(path, &bytes, intrinsics)
}

/// [`read_pcd`] on bytes already read; `path` names the source in errors.
pub fn read_pcd_bytes(path: &Path, bytes: &[u8], intrinsics: Option<Intrinsics>) -> Result<Frame> {
    let bad = |m: String| Error::input(path, m);
    let cloud = super::pcd::parse(bytes, MAX_PIXELS as usize).map_err(bad)?;
    let (width, height, xyz) = (cloud.width, cloud.height, cloud.xyz);
    let rgb: Vec<u8> = match cloud.rgb {
        Some(packed) => packed
            .iter()
            .flat_map(|&c| [(c >> 16) as u8, (c >> 8) as u8, c as u8])
            .collect(),
        None => vec![128; 3 * xyz.len()],
    };
    let depth: Vec<f32> = xyz
        .iter()
        .map(|p| {
            if p[2].is_finite() && p[2] > 0.0 {
                p[2]
            } else {
                f32::NAN
            }
        })
        .collect();
    if !depth.iter().any(|d| d.is_finite()) {
        return Err(bad("the cloud has no valid point".into()));
    }
    let k = match intrinsics {
        Some(k) if (k.width, k.height) == (width, height) => k,
        Some(k) => {
            return Err(bad(format!(
                "cloud is {width}x{height} but the camera is {}x{}",
                k.width, k.height
            )));
        }
        None => fit_intrinsics(&xyz, width, height)
            .ok_or_else(|| bad("cannot fit intrinsics to the cloud".into()))?,
    };
    Ok(Frame {
        color: rgb,
        depth,
        intrinsics: k,
        world_from_camera: None,
        support_plane: None,
    })
}

/// Least-squares pinhole fit of an organized cloud: u = fx (x/z) + cx, v = fy (y/z) + cy.
fn fit_intrinsics(xyz: &[[f32; 3]], width: u32, height: u32) -> Option<Intrinsics> {
    let fit = |coord: usize, pixel: &dyn Fn(usize) -> f64| -> Option<(f64, f64)> {
        let (mut n, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (i, p) in xyz.iter().enumerate() {
            if !(p[2].is_finite() && p[2] > 0.0 && p[coord].is_finite()) {
                continue;
            }
            let (x, y) = (p[coord] as f64 / p[2] as f64, pixel(i));
            n += 1.0;
            sx += x;
            sy += y;
            sxx += x * x;
            sxy += x * y;
        }
        let det = n * sxx - sx * sx;
        (n >= 3.0 && det.abs() > 1e-12).then(|| {
            let f = (n * sxy - sx * sy) / det;
            (f, (sy - f * sx) / n)
        })
    };
    let w = width as usize;
    let (fx, cx) = fit(0, &|i| (i % w) as f64)?;
    let (fy, cy) = fit(1, &|i| (i / w) as f64)?;
    (fx > 0.0 && fy > 0.0).then_some(Intrinsics {
        fx,
        fy,
        cx,
        cy,
        width,
        height,
    })
}
