//! An external detector in Rust, speaking edgegrasp's JSON-lines protocol
//! (README, "Bring your own detector"): for every blob standing on the
//! table, a top-down grasp across the blob's principal axis, the highest
//! blob first.
//!
//!     cargo build --release --example topdown_detector
//!     edgegrasp eval --suite scenes/smoke.toml --out runs/topdown \
//!         --detector-cmd target/release/examples/topdown_detector --detector-name topdown_rs
//!
//! It reads `depth.npy` and `camera.json` (whose `world_from_camera` says
//! where "up" is) and ignores the colour image.

use edgegrasp::sensor::read::{read_camera, read_depth_npy};
use nalgebra::{
    Isometry3, Matrix2, Matrix4, Point3, Rotation3, Translation3, UnitQuaternion, Vector3,
};
use serde_json::{Value, json};
use std::io::{BufRead, Write};
use std::path::Path;

/// Points this far above the table (m) belong to objects.
const ABOVE_TABLE: f64 = 0.01;
/// Neighbouring pixels whose depths differ by more than this (m) are different blobs.
const SAME_BLOB: f64 = 0.01;
/// Blobs with fewer pixels are noise.
const MIN_PIXELS: usize = 80;
/// Free space beside the blob on each side when the hand opens (m).
const CLEARANCE: f64 = 0.01;

fn main() {
    let stdin = std::io::stdin();
    let mut stdout = std::io::stdout().lock();
    for line in stdin.lock().lines() {
        let Ok(line) = line else { break };
        let request: Value = match serde_json::from_str(&line) {
            Ok(v) => v,
            Err(_) => continue,
        };
        let frame = request["frame"].as_u64().unwrap_or(0);
        let reply = match grasps(&request) {
            Ok(grasps) => json!({"frame": frame, "grasps": grasps}),
            Err(e) => json!({"frame": frame, "error": e}),
        };
        writeln!(stdout, "{reply}").expect("stdout is open");
        stdout.flush().expect("stdout is open");
    }
}

/// The grasps of one request, highest blob first.
fn grasps(request: &Value) -> Result<Vec<Value>, String> {
    let path = |key: &str| {
        request[key]
            .as_str()
            .map(Path::new)
            .ok_or(format!("request has no '{key}'"))
    };
    let depth = read_depth_npy(path("depth_npy")?).map_err(|e| e.to_string())?;
    let camera = read_camera(path("camera")?).map_err(|e| e.to_string())?;
    let (l, d) = (
        request["gripper"]["l"].as_f64().unwrap_or(0.05),
        request["gripper"]["d"].as_f64().unwrap_or(0.08),
    );
    let world_from_camera = match camera.world_from_camera {
        Some(m) => isometry(&Matrix4::from_fn(|r, c| m[r][c])),
        // Without a pose, "up" is towards the camera.
        None => Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        ),
    };
    let (w, h) = (depth.width as usize, depth.height as usize);
    let world: Vec<Option<Point3<f64>>> = (0..w * h)
        .map(|i| {
            let z = depth.pixels[i] as f64;
            (z.is_finite() && z > 0.0).then(|| {
                let (u, v) = ((i % w) as f64, (i / w) as f64);
                let p = Point3::new(
                    (u - camera.cx) * z / camera.fx,
                    (v - camera.cy) * z / camera.fy,
                    z,
                );
                world_from_camera * p
            })
        })
        .collect();
    let table = table_height(&world).ok_or("no depth readings")?;
    let blobs = blobs(&world, &depth.pixels, w, h, table);
    let camera_from_world = world_from_camera.inverse();
    let mut out: Vec<(f64, Value)> = blobs
        .iter()
        .filter_map(|blob| grasp(blob, table, l, d))
        .map(|(height, centre, closing, width)| {
            let c = camera_from_world * centre;
            let a = camera_from_world.rotation * Vector3::new(0.0, 0.0, -1.0);
            let k = camera_from_world.rotation * closing;
            (
                height,
                json!({"center": [c.x, c.y, c.z], "approach": [a.x, a.y, a.z],
                       "closing": [k.x, k.y, k.z], "width": opening(width, d),
                       "score": height}),
            )
        })
        .collect();
    out.sort_by(|a, b| b.0.total_cmp(&a.0));
    Ok(out.into_iter().map(|(_, g)| g).collect())
}

fn isometry(m: &Matrix4<f64>) -> Isometry3<f64> {
    let r = m.fixed_view::<3, 3>(0, 0).into_owned();
    Isometry3::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    )
}

/// The table: the most common height, in 5 mm bins.
fn table_height(world: &[Option<Point3<f64>>]) -> Option<f64> {
    let mut bins = std::collections::BTreeMap::<i64, usize>::new();
    for p in world.iter().flatten() {
        *bins.entry((p.z / 0.005).floor() as i64).or_default() += 1;
    }
    let (bin, _) = bins.iter().max_by_key(|(b, n)| (**n, -**b))?;
    Some((*bin as f64 + 0.5) * 0.005)
}

/// Connected regions of object pixels (4-neighbours on one surface).
fn blobs(
    world: &[Option<Point3<f64>>],
    depth: &[f32],
    w: usize,
    h: usize,
    table: f64,
) -> Vec<Vec<Point3<f64>>> {
    let object = |i: usize| world[i].is_some_and(|p| p.z > table + ABOVE_TABLE);
    let mut seen = vec![false; w * h];
    let mut out = Vec::new();
    for start in 0..w * h {
        if seen[start] || !object(start) {
            continue;
        }
        seen[start] = true;
        let (mut stack, mut blob) = (vec![start], Vec::new());
        while let Some(i) = stack.pop() {
            blob.push(world[i].expect("object pixels have points"));
            let (u, v) = (i % w, i / w);
            let neighbours = [
                (u > 0).then(|| i - 1),
                (u + 1 < w).then(|| i + 1),
                (v > 0).then(|| i - w),
                (v + 1 < h).then(|| i + w),
            ];
            for j in neighbours.into_iter().flatten() {
                if !seen[j] && object(j) && ((depth[i] - depth[j]).abs() as f64) < SAME_BLOB {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        if blob.len() >= MIN_PIXELS {
            out.push(blob);
        }
    }
    out
}

/// A top-down grasp of a blob: its height above the table, the point
/// between the fingertips (world) and the closing axis (horizontal, across
/// the blob's principal axis) and the blob's width across it; None when the
/// blob is wider than the hand.
fn grasp(
    blob: &[Point3<f64>],
    table: f64,
    l: f64,
    d: f64,
) -> Option<(f64, Point3<f64>, Vector3<f64>, f64)> {
    let n = blob.len() as f64;
    let (mx, my) = (
        blob.iter().map(|p| p.x).sum::<f64>() / n,
        blob.iter().map(|p| p.y).sum::<f64>() / n,
    );
    let mut scatter = Matrix2::zeros();
    for p in blob {
        let q = nalgebra::Vector2::new(p.x - mx, p.y - my);
        scatter += q * q.transpose();
    }
    let eigen = scatter.symmetric_eigen();
    let minor = if eigen.eigenvalues[0] < eigen.eigenvalues[1] {
        0
    } else {
        1
    };
    let axis = eigen.eigenvectors.column(minor);
    let closing = Vector3::new(axis[0], axis[1], 0.0).normalize();
    let width = blob_width(blob, &closing);
    if width > d - CLEARANCE {
        return None;
    }
    let along: Vec<f64> = blob
        .iter()
        .map(|p| (p.coords - Vector3::new(mx, my, 0.0)).dot(&closing))
        .collect();
    let mid = (along.iter().copied().fold(f64::INFINITY, f64::min)
        + along.iter().copied().fold(f64::NEG_INFINITY, f64::max))
        / 2.0;
    let top = blob.iter().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max);
    // Fingertips 80 % of a finger below the top, but not into the table.
    let tip_z = (top - 0.8 * l).max(table + 0.012);
    let centre = Point3::new(mx + closing.x * mid, my + closing.y * mid, tip_z);
    Some((top - table, centre, closing, width))
}

/// The blob's extent along `closing` (m).
fn blob_width(blob: &[Point3<f64>], closing: &Vector3<f64>) -> f64 {
    let along = blob.iter().map(|p| p.coords.dot(closing));
    let (lo, hi) = along.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    });
    hi - lo
}

/// The opening: the width and a clearance each side, at most d.
fn opening(width: f64, d: f64) -> f64 {
    (width + 2.0 * CLEARANCE).min(d)
}
