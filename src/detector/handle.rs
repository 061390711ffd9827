//! The handle's local frame and the box queries every criterion is built on.

use super::cloud::Cloud;
use nalgebra::Vector3;

/// h = (c, f, n, a): a handle's centre and axes, in the camera frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandleFrame {
    /// c: the handle centre on the surface (m).
    pub center: Vector3<f64>,
    /// a: the closing axis, in the surface plane.
    pub closing: Vector3<f64>,
    /// f = n x a: along the fingers' contact lines.
    pub finger: Vector3<f64>,
    /// n: the surface normal, towards the camera; the approach is -n.
    pub normal: Vector3<f64>,
}

impl HandleFrame {
    /// Local coordinates (alpha along a, phi along f, nu along n) of a camera-frame point.
    pub fn local(&self, p: Vector3<f64>) -> Vector3<f64> {
        let d = p - self.center;
        Vector3::new(
            d.dot(&self.closing),
            d.dot(&self.finger),
            d.dot(&self.normal),
        )
    }

    pub fn to_camera(&self, local: Vector3<f64>) -> Vector3<f64> {
        self.center + self.closing * local.x + self.finger * local.y + self.normal * local.z
    }

    /// The closing axis a as a unit direction in the image at c.
    pub fn closing_in_image(&self, k: &crate::sensor::Intrinsics) -> nalgebra::Vector2<f64> {
        let project = |p: Vector3<f64>| nalgebra::Vector2::from(k.pixel(&p));
        let step = 0.01;
        let d =
            project(self.center + self.closing * step) - project(self.center - self.closing * step);
        d.try_normalize(1e-12).unwrap_or(nalgebra::Vector2::x())
    }
}

/// An axis-aligned box in a handle's local coordinates: [lo, hi] along a, f, n.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalBox {
    pub lo: Vector3<f64>,
    pub hi: Vector3<f64>,
}

impl LocalBox {
    pub fn new(alpha: (f64, f64), phi: (f64, f64), nu: (f64, f64)) -> LocalBox {
        LocalBox {
            lo: Vector3::new(alpha.0, phi.0, nu.0),
            hi: Vector3::new(alpha.1, phi.1, nu.1),
        }
    }

    pub fn contains(&self, q: &Vector3<f64>) -> bool {
        (0..3).all(|k| q[k] >= self.lo[k] && q[k] <= self.hi[k])
    }

    /// The part of the box at or below `nu` along n.
    pub fn below(&self, nu: f64) -> LocalBox {
        LocalBox {
            hi: Vector3::new(self.hi.x, self.hi.y, self.hi.z.min(nu)),
            ..*self
        }
    }

    pub fn corners(&self) -> [Vector3<f64>; 8] {
        crate::geometry::box_corners(self.lo, self.hi)
    }
}

/// The pixel rectangle [u0, u1) x [v0, v1) that holds a box's image.
pub fn image_bounds(
    cloud: &Cloud,
    frame: &HandleFrame,
    b: &LocalBox,
) -> (usize, usize, usize, usize) {
    let k = &cloud.intrinsics;
    let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for corner in b.corners() {
        let p = frame.to_camera(corner);
        if p.z < 1e-3 {
            // The box reaches behind the camera: search the whole image.
            return (0, 0, cloud.width, cloud.height);
        }
        let [u, v] = k.pixel(&p);
        (u0, v0, u1, v1) = (u0.min(u), v0.min(v), u1.max(u), v1.max(v));
    }
    let clamp = |x: f64, n: usize| x.clamp(0.0, n as f64) as usize;
    (
        clamp(u0.floor(), cloud.width),
        clamp(v0.floor(), cloud.height),
        clamp(u1.ceil() + 1.0, cloud.width),
        clamp(v1.ceil() + 1.0, cloud.height),
    )
}

/// The share of a box's volume that lies behind the observed surfaces
/// (unseen from the camera by more than `margin` m), sampled on a grid of
/// about `step` m; space outside the image or with no reading counts as seen.
pub fn unseen_fraction(
    cloud: &Cloud,
    frame: &HandleFrame,
    b: &LocalBox,
    step: f64,
    margin: f64,
) -> f64 {
    let counts = |lo: f64, hi: f64| (((hi - lo) / step).ceil() as usize).max(1);
    let n = [0, 1, 2].map(|k| counts(b.lo[k], b.hi[k]));
    let at = |k: usize, i: usize| b.lo[k] + (b.hi[k] - b.lo[k]) * (i as f64 + 0.5) / n[k] as f64;
    // The terms of `to_camera` per grid line, summed in its order (the same
    // point to the bit as `to_camera` of the grid point).
    let along_a: Vec<Vector3<f64>> = (0..n[0])
        .map(|i| frame.center + frame.closing * at(0, i))
        .collect();
    let along_f: Vec<Vector3<f64>> = (0..n[1]).map(|j| frame.finger * at(1, j)).collect();
    let along_n: Vec<Vector3<f64>> = (0..n[2]).map(|m| frame.normal * at(2, m)).collect();
    let k = &cloud.intrinsics;
    let (w, h) = (cloud.width as f64, cloud.height as f64);
    let mut hidden = 0usize;
    for a in &along_a {
        for f in &along_f {
            let af = a + f;
            for nu in &along_n {
                let p = af + nu;
                if p.z <= 1e-3 {
                    continue;
                }
                let (u, v) = (
                    (k.fx * p.x / p.z + k.cx).round(),
                    (k.fy * p.y / p.z + k.cy).round(),
                );
                if u < 0.0 || v < 0.0 || u >= w || v >= h {
                    continue;
                }
                let z = cloud.points[v as usize * cloud.width + u as usize].z as f64;
                if z.is_finite() && p.z > z + margin {
                    hidden += 1;
                }
            }
        }
    }
    hidden as f64 / (n[0] * n[1] * n[2]) as f64
}

/// Local coordinates of every cloud point inside a box.
pub fn points_in_box(cloud: &Cloud, frame: &HandleFrame, b: &LocalBox) -> Vec<Vector3<f64>> {
    pixels_in_box(cloud, frame, b)
        .into_iter()
        .map(|(_, q)| q)
        .collect()
}

/// Every cloud point inside a box: its pixel index and local coordinates.
pub fn pixels_in_box(
    cloud: &Cloud,
    frame: &HandleFrame,
    b: &LocalBox,
) -> Vec<(usize, Vector3<f64>)> {
    let (u0, v0, u1, v1) = image_bounds(cloud, frame, b);
    let k = &cloud.intrinsics;
    // Along a row the camera ray is linear in u, so the local coordinates of
    // the point at depth z are z (A + u B) - d with A, B fixed for the row.
    let rows = nalgebra::Matrix3::from_rows(&[
        frame.closing.transpose(),
        frame.finger.transpose(),
        frame.normal.transpose(),
    ]);
    let d = rows * frame.center;
    let b_step = rows * Vector3::new(1.0 / k.fx, 0.0, 0.0);
    let mut inside = Vec::new();
    for v in v0..v1 {
        let a0 = rows * Vector3::new((u0 as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0);
        for (j, p) in cloud.points[v * cloud.width + u0..v * cloud.width + u1]
            .iter()
            .enumerate()
        {
            let z = p.z as f64;
            if z.is_finite() {
                let q = (a0 + b_step * j as f64) * z - d;
                if b.contains(&q) {
                    inside.push((v * cloud.width + u0 + j, q));
                }
            }
        }
    }
    inside
}
