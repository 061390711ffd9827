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

/// The largest frame accepted (a guard against absurd headers).
const MAX_PIXELS: u64 = 50_000_000;

fn check_size(path: &Path, width: u64, height: u64) -> Result<()> {
    if width == 0 || height == 0 || width * height > MAX_PIXELS {
        return Err(Error::input(
            path,
            format!("image size {width}x{height} is empty or too large"),
        ));
    }
    Ok(())
}

fn decode(path: &Path) -> Result<image::DynamicImage> {
    let reader = image::ImageReader::open(path)
        .map_err(|e| Error::input(path, format!("cannot read: {e}")))?;
    let reader = reader
        .with_guessed_format()
        .map_err(|e| Error::input(path, format!("cannot read: {e}")))?;
    let img = reader
        .decode()
        .map_err(|e| Error::input(path, format!("not a readable image: {e}")))?;
    check_size(path, img.width() as u64, img.height() as u64)?;
    Ok(img)
}

/// Colour image as RGB8: RGB, RGBA (alpha dropped) and grey are accepted.
pub fn read_color(path: &Path) -> Result<Raster<u8>> {
    let img = decode(path)?;
    let rgb = img.into_rgb8();
    Ok(Raster {
        width: rgb.width(),
        height: rgb.height(),
        pixels: rgb.into_raw(),
    })
}

/// Depth PNG (16-bit grey) in metres: value * `depth_scale`; 0 = no reading (NaN).
pub fn read_depth_png(path: &Path, depth_scale: f64) -> Result<Raster<f32>> {
    let img = decode(path)?;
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
    let bytes = std::fs::read(path).map_err(|e| Error::input(path, format!("cannot read: {e}")))?;
    let bad = |m: String| Error::input(path, m);
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(|e| bad(format!("not a .npy file: {e}")))?;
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

/// `camera.json` with DESIGN.md's keys (`fx fy cx cy width height`), or the
/// keys of the UCN dataset (`x_offset y_offset img_width img_height`).
pub fn read_camera(path: &Path) -> Result<CameraFile> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::input(path, format!("cannot read: {e}")))?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Error::input(path, format!("not valid JSON: {e}")))?;
    let get = |keys: &[&str]| {
        keys.iter()
            .find_map(|k| value.get(*k).and_then(|v| v.as_f64()))
    };
    let need = |keys: &[&str]| {
        get(keys).ok_or_else(|| Error::input(path, format!("missing number '{}'", keys[0])))
    };
    let camera = CameraFile {
        fx: need(&["fx"])?,
        fy: need(&["fy"])?,
        cx: need(&["cx", "x_offset"])?,
        cy: need(&["cy", "y_offset"])?,
        width: need(&["width", "img_width"])? as u32,
        height: need(&["height", "img_height"])? as u32,
        depth_scale: get(&["depth_scale"]),
        world_from_camera: match value.get("world_from_camera") {
            None => None,
            Some(v) => Some(serde_json::from_value(v.clone()).map_err(|_| {
                Error::input(path, "world_from_camera must be a 4x4 array of numbers")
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
    if c.width == 0 || c.height == 0 {
        return Err("width and height must be positive".into());
    }
    if let Some(s) = c.depth_scale {
        if !(s.is_finite() && s > 0.0) {
            return Err(format!("depth_scale must be positive, got {s}"));
        }
    }
    Ok(())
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
    let intrinsics = Intrinsics {
        fx: camera.fx,
        fy: camera.fy,
        cx: camera.cx,
        cy: camera.cy,
        width: camera.width,
        height: camera.height,
    };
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
    // pcd-rs trusts header sizes; guard allocations and any panic on corrupt data.
    let parsed = std::panic::catch_unwind(|| parse_pcd(&bytes))
        .map_err(|_| bad("corrupt PCD data".into()))?;
    let (width, height, xyz, rgb) = parsed.map_err(bad)?;
    check_size(path, width as u64, height as u64)?;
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
    })
}

type PcdParts = (u32, u32, Vec<[f32; 3]>, Vec<u8>);

fn parse_pcd(bytes: &[u8]) -> Result<PcdParts, String> {
    use pcd_rs::{DynReader, Field};
    let reader = DynReader::from_bytes(bytes).map_err(|e| format!("not a readable PCD: {e}"))?;
    let meta = reader.meta().clone();
    let (width, height) = (meta.width, meta.height);
    if height <= 1 {
        return Err(format!(
            "the cloud is not organized (height {height}); an image-shaped cloud is needed"
        ));
    }
    if width.saturating_mul(height) > MAX_PIXELS || meta.num_points != width * height {
        return Err(format!(
            "{} points do not fill {width}x{height}",
            meta.num_points
        ));
    }
    let names: Vec<String> = meta.field_defs.iter().map(|f| f.name.clone()).collect();
    let index = |name: &str| names.iter().position(|n| n == name);
    let (Some(ix), Some(iy), Some(iz)) = (index("x"), index("y"), index("z")) else {
        return Err(format!("fields must include x y z, found {names:?}"));
    };
    let irgb = index("rgb").or_else(|| index("rgba"));
    let scalar = |f: &Field| -> Option<f64> {
        match f {
            Field::F32(v) => v.first().map(|&x| x as f64),
            Field::F64(v) => v.first().copied(),
            _ => None,
        }
    };
    let packed = |f: &Field| -> Option<u32> {
        match f {
            Field::U32(v) => v.first().copied(),
            Field::I32(v) => v.first().map(|&x| x as u32),
            Field::F32(v) => v.first().map(|x| x.to_bits()),
            _ => None,
        }
    };
    let n = (width * height) as usize;
    let (mut xyz, mut rgb) = (Vec::with_capacity(n), Vec::with_capacity(3 * n));
    for record in reader {
        let record = record.map_err(|e| format!("corrupt point data: {e}"))?;
        let f = &record.0;
        let coord = |i: usize| f.get(i).and_then(scalar).map(|v| v as f32);
        let (Some(x), Some(y), Some(z)) = (coord(ix), coord(iy), coord(iz)) else {
            return Err("x y z must be float fields".into());
        };
        xyz.push([x, y, z]);
        let c = irgb
            .and_then(|i| f.get(i))
            .and_then(packed)
            .unwrap_or(0x808080);
        rgb.extend_from_slice(&[(c >> 16) as u8, (c >> 8) as u8, c as u8]);
    }
    if xyz.len() != n {
        return Err(format!("truncated: {} of {n} points", xyz.len()));
    }
    Ok((width as u32, height as u32, xyz, rgb))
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
