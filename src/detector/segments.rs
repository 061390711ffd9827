//! Segmentation (paper, "Region Growing"): smooth surface segments by region
//! growing (Rabbani et al. 2006, with PCL's semantics) on the organized grid,
//! and per segment the Darboux frame: centroid, mean normal, PCA major and
//! minor axes, and extents along them.

use super::cloud::{Cloud, same_surface};
use super::config::DetectorConfig;
use crate::geometry::eigen::symmetric2_major_axis;
use crate::geometry::rectangle::min_area_rectangle_axis;
use nalgebra::{Matrix3, Vector2, Vector3};

/// Label of pixels in no kept segment.
pub const UNSEGMENTED: u32 = u32::MAX;

/// One smooth surface patch.
#[derive(Clone, Debug)]
pub struct Segment {
    pub id: u32,
    /// Pixel indices (v * width + u) of its points.
    pub pixels: Vec<u32>,
    /// Pixels of the segment with a 4-neighbour outside it: E_s candidates.
    pub boundary: Vec<u32>,
    /// Centroid (m, camera frame).
    pub centroid: Vector3<f64>,
    /// n: mean normal, unit, facing the camera.
    pub normal: Vector3<f64>,
    /// In-plane PCA axes (unit, orthogonal to `normal`), major first.
    pub major: Vector3<f64>,
    pub minor: Vector3<f64>,
    /// Extent along `major` and `minor`: (min, max) of (p - centroid) . axis (m).
    pub major_extent: (f64, f64),
    pub minor_extent: (f64, f64),
}

/// The segments of a frame and the label of every pixel.
#[derive(Clone, Debug)]
pub struct Segmentation {
    pub labels: Vec<u32>,
    pub segments: Vec<Segment>,
}

/// Region growing: seeds in ascending curvature; a 4-neighbour on the same
/// surface joins when its normal is within `smoothness_deg` of the current
/// seed's, and becomes a seed itself when its curvature is below
/// `curvature_threshold`; segments under `min_segment_points` are dropped.
pub fn grow_segments(cloud: &Cloud, config: &DetectorConfig) -> Segmentation {
    let (w, h) = (cloud.width, cloud.height);
    let n = w * h;
    let cos_smooth = config.smoothness_deg.to_radians().cos();
    // Seeds in ascending curvature: a counting sort on a fine quantisation is
    // exact enough for the order and linear in the pixel count.
    const BUCKETS: usize = 4096;
    let bucket = |c: f32| ((c * 3.0).clamp(0.0, 1.0) * (BUCKETS - 1) as f32) as usize;
    let mut counts = vec![0usize; BUCKETS + 1];
    for i in 0..n {
        if cloud.has_normal(i) {
            counts[bucket(cloud.curvature[i]) + 1] += 1;
        }
    }
    for b in 0..BUCKETS {
        counts[b + 1] += counts[b];
    }
    let mut order = vec![0u32; counts[BUCKETS]];
    for i in 0..n {
        if cloud.has_normal(i) {
            let b = bucket(cloud.curvature[i]);
            order[counts[b]] = i as u32;
            counts[b] += 1;
        }
    }

    let mut labels = vec![UNSEGMENTED; n];
    let mut visited = vec![false; n];
    let mut segments = Vec::new();
    let mut stack = Vec::new();
    let mut members = Vec::new();
    for &seed in &order {
        let seed = seed as usize;
        if visited[seed] {
            continue;
        }
        visited[seed] = true;
        members.clear();
        members.push(seed as u32);
        stack.clear();
        stack.push(seed);
        while let Some(cur) = stack.pop() {
            let (nc, zc) = (cloud.normals[cur], cloud.depth[cur]);
            for nb in crate::geometry::neighbours4(cur, w, h) {
                if visited[nb]
                    || !cloud.has_normal(nb)
                    || !same_surface(zc, cloud.depth[nb], config.discontinuity_ratio)
                {
                    continue;
                }
                if nc.dot(&cloud.normals[nb]) < cos_smooth {
                    continue;
                }
                visited[nb] = true;
                members.push(nb as u32);
                if cloud.curvature[nb] < config.curvature_threshold {
                    stack.push(nb);
                }
            }
        }
        if members.len() >= config.min_segment_points {
            let id = segments.len() as u32;
            for &m in &members {
                labels[m as usize] = id;
            }
            segments.push(members.clone());
        }
    }
    snap_to_planes(cloud, &mut labels, &mut segments, config);
    let segments = segments
        .into_iter()
        .enumerate()
        .map(|(id, pixels)| describe(cloud, &labels, id as u32, pixels, config))
        .collect();
    Segmentation { labels, segments }
}

/// Normals near a crease mix both faces, so growing stops a few pixels short
/// of a box's edge. Planar segments take back the unsegmented pixels next to
/// them that lie on their plane (within `plane_tolerance`) and on their
/// surface, up to `normal_max_radius_px` steps: the band the normals blurred.
fn snap_to_planes(
    cloud: &Cloud,
    labels: &mut [u32],
    segments: &mut [Vec<u32>],
    config: &DetectorConfig,
) {
    let (w, h) = (cloud.width, cloud.height);
    let tol = config.plane_tolerance as f32;
    for (id, pixels) in segments.iter_mut().enumerate() {
        let id = id as u32;
        let n = pixels.len() as f32;
        let centroid = pixels.iter().fold(Vector3::<f32>::zeros(), |acc, &i| {
            acc + cloud.point(i as usize)
        }) / n;
        let normal = pixels.iter().fold(Vector3::<f32>::zeros(), |acc, &i| {
            acc + cloud.normals[i as usize]
        });
        let Some(normal) = normal.try_normalize(1e-9) else {
            continue;
        };
        let off_plane = |i: usize| (cloud.point(i) - centroid).dot(&normal).abs();
        let rms = (pixels
            .iter()
            .map(|&i| off_plane(i as usize).powi(2))
            .sum::<f32>()
            / n)
            .sqrt();
        if rms > tol / 2.0 {
            continue; // a curved segment: its edge is not a crease of a plane
        }
        let mut frontier: Vec<usize> = pixels.iter().map(|&i| i as usize).collect();
        for _ in 0..config.normal_max_radius_px {
            let mut next = Vec::new();
            for &cur in &frontier {
                let zc = cloud.depth[cur];
                for nb in crate::geometry::neighbours4(cur, w, h) {
                    let z = cloud.depth[nb];
                    if labels[nb] == UNSEGMENTED
                        && z.is_finite()
                        && same_surface(zc, z, config.discontinuity_ratio)
                        && off_plane(nb) <= tol
                    {
                        labels[nb] = id;
                        pixels.push(nb as u32);
                        next.push(nb);
                    }
                }
            }
            if next.is_empty() {
                break;
            }
            frontier = next;
        }
    }
}

/// Centroid, mean normal, in-plane axes and extents of one segment. The axes
/// are PCA's, except where PCA cannot tell them apart (minor / major
/// variance above `pca_ambiguous_ratio`: a square face, a disc): there the
/// sides of the minimum-area bounding rectangle, which lie along a square's
/// edges, as a parallel gripper must close.
fn describe(
    cloud: &Cloud,
    labels: &[u32],
    id: u32,
    pixels: Vec<u32>,
    config: &DetectorConfig,
) -> Segment {
    let w = cloud.width;
    let count = pixels.len() as f64;
    let mut sum = Vector3::zeros();
    let mut normal_sum = Vector3::zeros();
    let mut second = Matrix3::zeros();
    for &i in &pixels {
        let p = cloud.point(i as usize).cast::<f64>();
        sum += p;
        second += p * p.transpose();
        normal_sum += cloud.normals[i as usize].cast::<f64>();
    }
    let centroid = sum / count;
    let normal = normal_sum.try_normalize(1e-12).unwrap_or(-Vector3::z());
    let cov = second / count - centroid * centroid.transpose();
    // An orthonormal basis of the tangent plane, then 2-D PCA inside it.
    let helper = if normal.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = normal.cross(&helper).normalize();
    let e2 = normal.cross(&e1);
    let (a, b, c) = (
        e1.dot(&(cov * e1)),
        e1.dot(&(cov * e2)),
        e2.dot(&(cov * e2)),
    );
    let (mut axis, l1, l2) = symmetric2_major_axis(a, b, c);
    if l2 > config.pca_ambiguous_ratio * l1 {
        let in_plane: Vec<Vector2<f64>> = pixels
            .iter()
            .map(|&i| {
                let d = cloud.point(i as usize).cast::<f64>() - centroid;
                Vector2::new(d.dot(&e1), d.dot(&e2))
            })
            .collect();
        axis = min_area_rectangle_axis(&in_plane).unwrap_or(axis);
    }
    let major = (e1 * axis.x + e2 * axis.y).normalize();
    let minor = normal.cross(&major);
    let mut major_extent = (f64::MAX, f64::MIN);
    let mut minor_extent = (f64::MAX, f64::MIN);
    for &i in &pixels {
        let d = cloud.point(i as usize).cast::<f64>() - centroid;
        let (s, t) = (d.dot(&major), d.dot(&minor));
        major_extent = (major_extent.0.min(s), major_extent.1.max(s));
        minor_extent = (minor_extent.0.min(t), minor_extent.1.max(t));
    }
    let h = cloud.height;
    let boundary = pixels
        .iter()
        .copied()
        .filter(|&i| {
            let (u, v) = (i as usize % w, i as usize / w);
            let outside = |j: usize| labels[j] != id;
            u == 0
                || v == 0
                || u + 1 == w
                || v + 1 == h
                || outside(i as usize - 1)
                || outside(i as usize + 1)
                || outside(i as usize - w)
                || outside(i as usize + w)
        })
        .collect();
    Segment {
        id,
        pixels,
        boundary,
        centroid,
        normal,
        major,
        minor,
        major_extent,
        minor_extent,
    }
}
