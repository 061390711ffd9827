//! The input (paper, "Segment the cloud into patches"): the organized
//! cloud from depth and K, with per-pixel normals and curvature from the
//! organized neighbourhood, never mixing points across a depth discontinuity.

use super::config::DetectorConfig;
use crate::geometry::eigen::{
    symmetric3_eigenvalues, symmetric3_eigenvector, symmetric3_smallest_eigenvalue,
};
use crate::sensor::{Frame, Intrinsics};
use nalgebra::{Matrix3, Vector3};

/// The organized point cloud of a frame and its differential geometry.
#[derive(Clone, Debug)]
pub struct Cloud {
    pub width: usize,
    pub height: usize,
    pub intrinsics: Intrinsics,
    /// Camera-frame points (m); NaN where there is no reading.
    pub points: Vec<Vector3<f32>>,
    /// Unit normals facing the camera; NaN where undefined.
    pub normals: Vec<Vector3<f32>>,
    /// lambda_min / (lambda_0 + lambda_1 + lambda_2) of the local scatter; NaN where undefined.
    pub curvature: Vec<f32>,
}

impl Cloud {
    pub fn is_valid(&self, i: usize) -> bool {
        self.points[i].z.is_finite()
    }
    pub fn has_normal(&self, i: usize) -> bool {
        self.normals[i].x.is_finite()
    }
    pub fn valid_points(&self) -> usize {
        (0..self.points.len()).filter(|&i| self.is_valid(i)).count()
    }
}

/// Whether two depths lie on one surface: |z1 - z2| <= ratio * min(z1, z2).
#[inline]
pub fn same_surface(z1: f32, z2: f32, ratio: f32) -> bool {
    (z1 - z2).abs() <= ratio * z1.min(z2)
}

/// Summed-area table of the 10 moments of the valid points (count, x, y, z, and the 6 products).
struct Moments {
    stride: usize,
    sums: Vec<[f64; 10]>,
}

impl Moments {
    fn new(points: &[Vector3<f32>], width: usize, height: usize) -> Moments {
        let stride = width + 1;
        let mut sums = vec![[0.0f64; 10]; stride * (height + 1)];
        for v in 0..height {
            let mut row = [0.0f64; 10];
            for u in 0..width {
                let p = points[v * width + u];
                if p.z.is_finite() {
                    let (x, y, z) = (p.x as f64, p.y as f64, p.z as f64);
                    let m = [1.0, x, y, z, x * x, x * y, x * z, y * y, y * z, z * z];
                    for k in 0..10 {
                        row[k] += m[k];
                    }
                }
                let above = sums[v * stride + u + 1];
                let cell = &mut sums[(v + 1) * stride + u + 1];
                for k in 0..10 {
                    cell[k] = above[k] + row[k];
                }
            }
        }
        Moments { stride, sums }
    }

    /// Moments over pixels [u0, u1) x [v0, v1).
    fn window(&self, u0: usize, v0: usize, u1: usize, v1: usize) -> [f64; 10] {
        let s = self.stride;
        let (a, b, c, d) = (
            &self.sums[v0 * s + u0],
            &self.sums[v0 * s + u1],
            &self.sums[v1 * s + u0],
            &self.sums[v1 * s + u1],
        );
        std::array::from_fn(|k| d[k] - b[k] - c[k] + a[k])
    }
}

/// Scatter matrix of the points the moments sum (m[0] > 0).
fn covariance(m: &[f64; 10]) -> Matrix3<f64> {
    let n = m[0];
    let mean = Vector3::new(m[1], m[2], m[3]) / n;
    Matrix3::new(
        m[4] / n - mean.x * mean.x,
        m[5] / n - mean.x * mean.y,
        m[6] / n - mean.x * mean.z,
        m[5] / n - mean.x * mean.y,
        m[7] / n - mean.y * mean.y,
        m[8] / n - mean.y * mean.z,
        m[6] / n - mean.x * mean.z,
        m[8] / n - mean.y * mean.z,
        m[9] / n - mean.z * mean.z,
    )
}

/// Normal (facing the camera at the origin) and curvature from the moments of a neighbourhood.
fn normal_from_moments(m: &[f64; 10], at: Vector3<f32>) -> Option<(Vector3<f32>, f32)> {
    let n = m[0];
    if n < 6.0 {
        return None;
    }
    let cov = covariance(m);
    let trace = cov.trace();
    if trace <= 0.0 || !trace.is_finite() {
        return None;
    }
    let smallest = symmetric3_smallest_eigenvalue(&cov);
    let mut normal = symmetric3_eigenvector(&cov, smallest)?;
    if normal.dot(&at.cast::<f64>()) > 0.0 {
        normal = -normal;
    }
    Some((normal.cast::<f32>(), (smallest.max(0.0) / trace) as f32))
}

/// Standard error (rad) of the normal a plane fit to these moments gives:
/// sqrt(lambda_min / (N lambda_mid)), the residual against the narrower
/// in-plane spread; infinite where there are too few points to fit.
fn normal_error(m: &[f64; 10]) -> f64 {
    let n = m[0];
    if n < 6.0 {
        return f64::INFINITY;
    }
    let [_, mid, min] = symmetric3_eigenvalues(&covariance(m));
    if mid <= 0.0 {
        return f64::INFINITY;
    }
    (min.max(0.0) / (n * mid)).sqrt()
}

/// Builds the cloud and its normals. Windows wholly on one surface use the
/// summed-area table (O(1) a pixel); windows across a discontinuity or a hole
/// fall back to an explicit sum over the neighbours on the centre's surface.
pub fn build_cloud(frame: &Frame, config: &DetectorConfig) -> Cloud {
    build_cloud_on(frame, config, false)
}

/// [`build_cloud`], its rows spread over rayon's current pool when
/// `parallel`: the same cloud either way.
pub(crate) fn build_cloud_on(frame: &Frame, config: &DetectorConfig, parallel: bool) -> Cloud {
    let (w, h) = (frame.width() as usize, frame.height() as usize);
    let k = &frame.intrinsics;
    let points: Vec<Vector3<f32>> = (0..w * h)
        .map(|i| {
            let z = frame.depth[i];
            if !(z.is_finite() && z > 0.0) {
                return Vector3::repeat(f32::NAN);
            }
            let (u, v) = ((i % w) as f64, (i / w) as f64);
            let p = k.back_project(u, v, z as f64);
            if config
                .roi
                .is_some_and(|roi| !roi.contains([p.x, p.y, z as f64]))
            {
                return Vector3::repeat(f32::NAN);
            }
            Vector3::new(p.x as f32, p.y as f32, z)
        })
        .collect();
    let ratio = config.discontinuity_ratio;
    // The depth range around each pixel (holes ignored) tells whether its
    // whole neighbourhood lies on its surface.
    let r_max = config.normal_max_radius_px.max(2);
    let depths: Vec<f32> = points.iter().map(|p| p.z).collect();
    let near = window_extreme(&depths, w, h, r_max, f32::min, f32::INFINITY);
    let far = window_extreme(&depths, w, h, r_max, f32::max, f32::NEG_INFINITY);
    let moments = Moments::new(&points, w, h);
    // The neighbourhood spans `normal_radius` metres on the surface, whatever the range.
    let (r_min, r_max) = (2usize, config.normal_max_radius_px.max(2));
    let radius_at =
        |z: f32| ((config.normal_radius * k.fx / z as f64).round() as usize).clamp(r_min, r_max);
    let max_edge_error = (config.edge_normal_error_deg as f64).to_radians();
    let row = |v: usize| -> Vec<(Vector3<f32>, f32)> {
        (0..w)
            .map(|u| {
                let i = v * w + u;
                let p = points[i];
                if !p.z.is_finite() {
                    return (Vector3::repeat(f32::NAN), f32::NAN);
                }
                let r = radius_at(p.z);
                let (v0, v1) = (v.saturating_sub(r), (v + r + 1).min(h));
                let (u0, u1) = (u.saturating_sub(r), (u + r + 1).min(w));
                let clean = same_surface(p.z, near[i], ratio) && same_surface(p.z, far[i], ratio);
                let m = if clean {
                    moments.window(u0, v0, u1, v1)
                } else {
                    // Near a discontinuity: explicit sums on this surface only, over a
                    // small window, or the full one where its normal is too uncertain.
                    let small = r.min(EDGE_RADIUS_PX);
                    let win = (
                        u.saturating_sub(small),
                        v.saturating_sub(small),
                        (u + small + 1).min(w),
                        (v + small + 1).min(h),
                    );
                    let m = explicit_moments(&points, w, win, p.z, ratio);
                    if normal_error(&m) > max_edge_error {
                        explicit_moments(&points, w, (u0, v0, u1, v1), p.z, ratio)
                    } else {
                        m
                    }
                };
                normal_from_moments(&m, p).unwrap_or((Vector3::repeat(f32::NAN), f32::NAN))
            })
            .collect()
    };
    let (normals, curvature) = super::ordered_map(parallel, h, row)
        .into_iter()
        .flatten()
        .unzip();
    Cloud {
        width: w,
        height: h,
        intrinsics: *k,
        points,
        normals,
        curvature,
    }
}

fn explicit_moments(
    points: &[Vector3<f32>],
    w: usize,
    win: (usize, usize, usize, usize),
    z: f32,
    ratio: f32,
) -> [f64; 10] {
    let (u0, v0, u1, v1) = win;
    let mut m = [0.0f64; 10];
    for vv in v0..v1 {
        for q in &points[vv * w + u0..vv * w + u1] {
            if q.z.is_finite() && same_surface(z, q.z, ratio) {
                let (x, y, z) = (q.x as f64, q.y as f64, q.z as f64);
                let add = [1.0, x, y, z, x * x, x * y, x * z, y * y, y * z, z * z];
                for k in 0..10 {
                    m[k] += add[k];
                }
            }
        }
    }
    m
}

/// Pixel half-size of the small explicit neighbourhood tried first next to a depth discontinuity.
const EDGE_RADIUS_PX: usize = 3;

/// Min or max over the (2r+1)^2 window of every pixel, ignoring NaN
/// (van Herk / Gil-Werman: three comparisons a pixel and pass, whatever r).
fn window_extreme(
    values: &[f32],
    w: usize,
    h: usize,
    r: usize,
    pick: impl Fn(f32, f32) -> f32 + Copy,
    neutral: f32,
) -> Vec<f32> {
    let clean: Vec<f32> = values
        .iter()
        .map(|&v| if v.is_finite() { v } else { neutral })
        .collect();
    let pass =
        |input: &[f32], len: usize, stride: usize, lines: usize, line_step: usize| -> Vec<f32> {
            let k = 2 * r + 1;
            let mut out = vec![neutral; input.len()];
            let (mut fwd, mut bwd) = (vec![neutral; len], vec![neutral; len]);
            for line in 0..lines {
                let at = |i: usize| input[line * line_step + i * stride];
                for i in 0..len {
                    fwd[i] = if i % k == 0 {
                        at(i)
                    } else {
                        pick(fwd[i - 1], at(i))
                    };
                }
                for i in (0..len).rev() {
                    bwd[i] = if i % k == k - 1 || i == len - 1 {
                        at(i)
                    } else {
                        pick(bwd[i + 1], at(i))
                    };
                }
                for i in 0..len {
                    let lo = i.saturating_sub(r);
                    let hi = (i + r).min(len - 1);
                    out[line * line_step + i * stride] = pick(bwd[lo], fwd[hi]);
                }
            }
            out
        };
    let rows = pass(&clean, w, 1, h, w);
    pass(&rows, h, w, w, 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 160 x 120 frame (f = 150 px) with depth `z(u, v)`.
    fn frame(z: impl Fn(usize, usize) -> f32) -> Frame {
        let (w, h) = (160usize, 120usize);
        Frame {
            color: vec![128; 3 * w * h],
            depth: (0..w * h).map(|i| z(i % w, i / w)).collect(),
            intrinsics: Intrinsics {
                fx: 150.0,
                fy: 150.0,
                cx: 80.0,
                cy: 60.0,
                width: w as u32,
                height: h as u32,
            },
            world_from_camera: None,
            support_plane: None,
        }
    }

    #[test]
    fn a_slanted_plane_has_its_own_normal() {
        // The plane z = 0.6 + 0.4 y (y = (v - cy) z / f), seen at about 22°:
        // its depth changes 6 % across a normal's window, so the normals come
        // from the explicit sums on the centre's surface.
        let f = frame(|_, v| {
            let t = (v as f32 - 60.0) / 150.0;
            0.6 / (1.0 - 0.4 * t)
        });
        let cloud = build_cloud(&f, &DetectorConfig::default());
        let truth = Vector3::new(0.0, 0.4, -1.0).normalize();
        for v in 10..110 {
            for u in 10..150 {
                let n = cloud.normals[v * 160 + u].cast::<f64>();
                assert!(n.dot(&truth) > 0.1f64.to_radians().cos(), "({u}, {v}): {n}");
            }
        }
    }

    #[test]
    fn a_step_seen_across_a_shadow_still_separates_the_surfaces() {
        // A box top at 0.5 m for u < 80, a 2-pixel shadow with no reading,
        // the table (tilted, z = 0.6 + 0.3 x) beyond.
        let table = |u: usize| {
            let t = (u as f32 - 80.0) / 150.0;
            0.6 / (1.0 - 0.3 * t)
        };
        let f = frame(|u, _| match u {
            0..80 => 0.5,
            80..82 => f32::NAN,
            _ => table(u),
        });
        let cloud = build_cloud(&f, &DetectorConfig::default());
        let table_normal = Vector3::new(0.3, 0.0, -1.0).normalize();
        for v in 10..110 {
            for u in 82..100 {
                let n = cloud.normals[v * 160 + u].cast::<f64>();
                assert!(
                    n.dot(&table_normal) > 1f64.to_radians().cos(),
                    "({u}, {v}): {n}"
                );
            }
            for u in 60..80 {
                let n = cloud.normals[v * 160 + u].cast::<f64>();
                assert!(n.z < -(1f64.to_radians().cos()), "({u}, {v}): {n}");
            }
        }
    }
}
