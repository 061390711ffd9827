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
    let order = seed_order(cloud);
    let mut steps = region_steps(cloud, config);
    let mut labels = vec![UNSEGMENTED; n];
    let mut segments = Vec::new();
    let mut stack = Vec::new();
    let mut members = Vec::new();
    for &seed in &order {
        let seed = seed as usize;
        if steps[seed] & VISITED != 0 {
            continue;
        }
        steps[seed] |= VISITED;
        members.clear();
        members.push(seed as u32);
        stack.clear();
        stack.push(seed);
        while let Some(cur) = stack.pop() {
            let open = steps[cur];
            // neighbours4's order: left, right, up, down (an index off the
            // grid has its side closed).
            let sides = [
                (LEFT, cur.wrapping_sub(1)),
                (RIGHT, cur + 1),
                (UP, cur.wrapping_sub(w)),
                (DOWN, cur + w),
            ];
            for (side, nb) in sides {
                if open & side == 0 {
                    continue;
                }
                if steps[nb] & VISITED != 0 {
                    continue;
                }
                steps[nb] |= VISITED;
                members.push(nb as u32);
                if steps[nb] & SEED != 0 {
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
    // Which pixels lie on the image's border (once, not two divisions a pixel).
    let on_border: Vec<bool> = (0..h)
        .flat_map(|v| (0..w).map(move |u| u == 0 || v == 0 || u + 1 == w || v + 1 == h))
        .collect();
    let segments = segments
        .into_iter()
        .enumerate()
        .map(|(id, pixels)| describe(cloud, &labels, &on_border, id as u32, pixels, config))
        .collect();
    Segmentation { labels, segments }
}

/// The pixels with a normal in ascending curvature, ties in pixel order: a
/// counting sort on a fine quantisation, exact enough for the order and
/// linear in the pixel count. Four quarters of the image are counted side by
/// side, each with its own counters, so that a run of pixels in one bucket
/// (a flat surface) does not wait on one counter.
fn seed_order(cloud: &Cloud) -> Vec<u32> {
    const BUCKETS: usize = 4096;
    const QUARTERS: usize = 4;
    const NONE: u16 = u16::MAX;
    let n = cloud.len();
    let quarter = n.div_ceil(QUARTERS);
    // keys[k][q]: the bucket of pixel q quarter + k.
    let mut keys = vec![[NONE; QUARTERS]; quarter];
    for (k, ks) in keys.iter_mut().enumerate() {
        for (q, key) in ks.iter_mut().enumerate() {
            let i = q * quarter + k;
            if i < n && cloud.has_normal(i) {
                let c = (cloud.curvature[i] * 3.0).clamp(0.0, 1.0);
                *key = (c * (BUCKETS - 1) as f32) as u16;
            }
        }
    }
    // Per bucket and quarter: the count, then where the next pixel goes.
    let mut next = vec![[0u32; QUARTERS]; BUCKETS];
    for ks in &keys {
        for (q, &key) in ks.iter().enumerate() {
            if key != NONE {
                next[key as usize][q] += 1;
            }
        }
    }
    let mut total = 0;
    for slot in next.iter_mut().flatten() {
        (*slot, total) = (total, total + *slot);
    }
    let mut order = vec![0u32; total as usize];
    for (k, ks) in keys.iter().enumerate() {
        for (q, &key) in ks.iter().enumerate() {
            if key != NONE {
                let slot = &mut next[key as usize][q];
                order[*slot as usize] = (q * quarter + k) as u32;
                *slot += 1;
            }
        }
    }
    order
}

/// [`region_steps`] bits: a region at the pixel may grow to its left, right,
/// upper or lower neighbour; the pixel may seed growth (curvature below the
/// threshold); it has joined a region.
const LEFT: u8 = 1;
const RIGHT: u8 = 2;
const UP: u8 = 4;
const DOWN: u8 = 8;
const SEED: u8 = 16;
const VISITED: u8 = 32;

/// Per pixel, the 4-neighbours a region holding it may take in: both have a
/// normal, the depths lie on one surface and the normals are within
/// `smoothness_deg` (each test symmetric, so one per pixel pair), and whether
/// its curvature lets it seed. Growing then reads one byte a pixel.
fn region_steps(cloud: &Cloud, config: &DetectorConfig) -> Vec<u8> {
    let (w, h) = (cloud.width, cloud.height);
    let cos_smooth = config.smoothness_deg.to_radians().cos();
    let ratio = config.discontinuity_ratio;
    // Branch-free, so that whole rows go through in vector lanes.
    let joins = |i: usize, j: usize| {
        let (zi, zj) = (cloud.depth[i], cloud.depth[j]);
        let (ni, nj) = (cloud.normals[i], cloud.normals[j]);
        ni.x.is_finite()
            & nj.x.is_finite()
            & same_surface(zi, zj, ratio)
            & (ni.dot(&nj) >= cos_smooth)
    };
    let mut steps = vec![0u8; w * h];
    for v in 0..h {
        let row = v * w;
        for (i, step) in steps.iter_mut().enumerate().skip(row).take(w) {
            let seed = cloud.has_normal(i) & (cloud.curvature[i] < config.curvature_threshold);
            *step |= SEED * u8::from(seed);
        }
        for i in row..row + w - 1 {
            let join = u8::from(joins(i, i + 1));
            steps[i] |= RIGHT * join;
            steps[i + 1] |= LEFT * join;
        }
        if v + 1 < h {
            for i in row..row + w {
                let join = u8::from(joins(i, i + w));
                steps[i] |= DOWN * join;
                steps[i + w] |= UP * join;
            }
        }
    }
    steps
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
        let (sum, normal) = pixels.iter().fold(
            (Vector3::<f32>::zeros(), Vector3::<f32>::zeros()),
            |(sum, normal), &i| {
                let i = i as usize;
                (sum + cloud.point(i), normal + cloud.normals[i])
            },
        );
        let centroid = sum / n;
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
    on_border: &[bool],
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
    let boundary = pixels
        .iter()
        .copied()
        .filter(|&i| {
            let outside = |j: usize| labels[j] != id;
            on_border[i as usize]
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensor::Intrinsics;

    #[test]
    fn a_region_steps_exactly_where_both_neighbours_have_normals_on_one_smooth_surface() {
        // A plane with a raised block (a depth step), a hole, a crease of
        // tilted normals and a high-curvature stripe.
        let k = Intrinsics {
            fx: 100.0,
            fy: 100.0,
            cx: 20.0,
            cy: 15.0,
            width: 40,
            height: 30,
        };
        let mut cloud = Cloud::of_depths(k, |u, v| match (u, v) {
            (10..20, 5..15) => 0.5,
            (30..33, 20..23) => f64::NAN,
            _ => 0.6,
        });
        for i in 0..cloud.len() {
            let u = i % 40;
            let tilt = if u >= 25 { 0.2 } else { 0.0 };
            if cloud.is_valid(i) {
                cloud.normals[i] = Vector3::new(tilt, 0.0, -1.0).normalize();
                cloud.curvature[i] = if u == 5 { 0.2 } else { 0.001 };
            }
        }
        let config = DetectorConfig::default();
        let steps = region_steps(&cloud, &config);
        let cos = config.smoothness_deg.to_radians().cos();
        let joins = |i: usize, j: usize| {
            cloud.has_normal(i)
                && cloud.has_normal(j)
                && same_surface(cloud.depth[i], cloud.depth[j], config.discontinuity_ratio)
                && cloud.normals[i].dot(&cloud.normals[j]) >= cos
        };
        let mut open = [0usize; 2];
        for (i, &step) in steps.iter().enumerate() {
            let (u, v) = (i % 40, i / 40);
            let sides = [
                (LEFT, u > 0, i.wrapping_sub(1)),
                (RIGHT, u + 1 < 40, i + 1),
                (UP, v > 0, i.wrapping_sub(40)),
                (DOWN, v + 1 < 30, i + 40),
            ];
            for (side, inside, j) in sides {
                let expected = inside && joins(i, j);
                assert_eq!(
                    steps[i] & side != 0,
                    expected,
                    "pixel ({u}, {v}), side {side}"
                );
                open[usize::from(expected)] += 1;
            }
            let seed = cloud.has_normal(i) && cloud.curvature[i] < config.curvature_threshold;
            assert_eq!(step & SEED != 0, seed, "pixel ({u}, {v})");
        }
        // The step, the crease and the hole close sides; most stay open.
        assert!(open[0] > 100 && open[1] > 3000, "{open:?}");
    }
}
