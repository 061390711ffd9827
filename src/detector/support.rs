//! The support the objects stand on: the frame's dominant plane (a table, a
//! bin's floor), found by RANSAC on the organized cloud and refined by least
//! squares on its inliers. The paper grasps "surfaces that belong to the
//! object": segments on the support are not objects, and the half-space
//! below it is solid for every test of the hand.

use super::cloud::Cloud;
use super::config::DetectorConfig;
use super::handle::{HandleFrame, LocalBox};
use super::segments::Segment;
use nalgebra::{Matrix3, Vector3};
use std::collections::HashSet;
use std::hash::{BuildHasherDefault, Hasher};

/// A plane n . p + offset = 0 with n the unit normal towards the camera:
/// `height` is positive on the camera's side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Support {
    pub normal: Vector3<f64>,
    pub offset: f64,
    /// Share of the frame's valid points within the inlier distance.
    pub inlier_fraction: f64,
}

impl Support {
    /// Signed height of a camera-frame point above the support (m).
    pub fn height(&self, p: &Vector3<f64>) -> f64 {
        self.normal.dot(p) + self.offset
    }

    /// The lowest height of a box given in handle coordinates.
    pub fn box_floor(&self, frame: &HandleFrame, b: &LocalBox) -> f64 {
        b.corners()
            .iter()
            .map(|&c| self.height(&frame.to_camera(c)))
            .fold(f64::MAX, f64::min)
    }

    /// Whether a camera-frame point is part of the support: within the
    /// inlier distance of the plane, or below it.
    pub fn holds_point(&self, p: &Vector3<f64>, config: &DetectorConfig) -> bool {
        self.height(p) < config.support_distance
    }

    /// Whether a segment is part of the support: most (80 %) of its points
    /// within the inlier distance of the plane, or below it. Its normal does
    /// not matter: on a noisy sensor a fragment of table beside an object tilts.
    pub fn holds(&self, cloud: &Cloud, seg: &Segment, config: &DetectorConfig) -> bool {
        if seg.pixels.is_empty() {
            return false;
        }
        mostly(&seg.pixels, |&i| {
            self.holds_point(&cloud.point(i as usize).cast::<f64>(), config)
        })
    }
}

/// Which segments are fixed structure rather than objects: those longer
/// than any object the hand is asked to pick (`max_object_length`), as a
/// bin's wall or rim, a table's edge or a robot's rail are; and the pieces
/// sensor noise broke off them: a segment with 80 % of its points on a
/// structure segment's plane (within `support_distance`) and a boundary
/// point within `structure_join_distance` of that segment's. Off with the
/// support model (`stages.support`).
pub fn structure(cloud: &Cloud, segments: &[Segment], config: &DetectorConfig) -> Vec<bool> {
    let long: Vec<bool> = segments
        .iter()
        .map(|s| {
            config.stages.support && s.major_extent.1 - s.major_extent.0 > config.max_object_length
        })
        .collect();
    let point = |i: &u32| cloud.point(*i as usize).cast::<f64>();
    // Each long segment's boundary, hashed in cells of the join distance: a
    // point is within it of the boundary only if a neighbouring cell holds one.
    let cell = config.structure_join_distance.max(1e-4);
    let key = |p: Vector3<f64>| (p / cell).map(|c| c.floor() as i64);
    let cells: Vec<Option<CellSet>> = segments
        .iter()
        .zip(&long)
        .map(|(s, &is_long)| is_long.then(|| s.boundary.iter().map(|i| key(point(i))).collect()))
        .collect();
    let near = |grid: &CellSet, p: Vector3<f64>| {
        let k = key(p);
        (-1..=1).any(|x| {
            (-1..=1).any(|y| (-1..=1).any(|z| grid.contains(&(k + Vector3::new(x, y, z)))))
        })
    };
    // The range of each segment's boundary cells: a piece whose range, one
    // cell wider, misses a wall's has no boundary point `near` it.
    let ranges: Vec<(Vector3<i64>, Vector3<i64>)> = segments
        .iter()
        .map(|s| {
            let start = (Vector3::repeat(i64::MAX), Vector3::repeat(i64::MIN));
            s.boundary.iter().fold(start, |(lo, hi), i| {
                let k = key(point(i));
                (lo.inf(&k), hi.sup(&k))
            })
        })
        .collect();
    let may_touch = |(a_lo, a_hi): (Vector3<i64>, Vector3<i64>),
                     (b_lo, b_hi): (Vector3<i64>, Vector3<i64>)| {
        (0..3).all(|c| a_lo[c] <= b_hi[c].saturating_add(1) && b_lo[c] <= a_hi[c].saturating_add(1))
    };
    segments
        .iter()
        .enumerate()
        .map(|(k, piece)| {
            long[k]
                || !piece.pixels.is_empty()
                    && segments
                        .iter()
                        .zip(&cells)
                        .enumerate()
                        .any(|(j, (wall, grid))| {
                            let Some(grid) = grid else { return false };
                            let is_on = |i: &u32| {
                                (point(i) - wall.centroid).dot(&wall.normal).abs()
                                    < config.support_distance
                            };
                            may_touch(ranges[k], ranges[j])
                                && mostly(&piece.pixels, is_on)
                                && piece.boundary.iter().any(|i| near(grid, point(i)))
                        })
        })
        .collect()
}

/// Grid cells, hashed by [`CellHasher`].
type CellSet = HashSet<Vector3<i64>, BuildHasherDefault<CellHasher>>;

/// A multiply-rotate hash of a cell's integer coordinates: the cells are
/// the detector's own, not an adversary's, and SipHash was most of
/// [`structure`]'s time.
#[derive(Default)]
struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }
    fn write_u64(&mut self, word: u64) {
        self.0 = (self.0.rotate_left(5) ^ word).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
    fn write_i64(&mut self, word: i64) {
        self.write_u64(word as u64);
    }
    fn write_usize(&mut self, word: usize) {
        self.write_u64(word as u64);
    }
}

/// Whether at least 80 % of `items` pass `test`, stopping as soon as the
/// answer is certain.
fn mostly<T>(items: &[T], test: impl Fn(&T) -> bool) -> bool {
    let enough = |n: usize| n as f64 >= 0.8 * items.len() as f64;
    let mut passed = 0;
    for (k, item) in items.iter().enumerate() {
        passed += usize::from(test(item));
        if enough(passed) {
            return true;
        }
        if !enough(passed + items.len() - k - 1) {
            return false;
        }
    }
    enough(passed)
}

/// SplitMix64 as a stream: the seeded, portable draws of the RANSAC samples.
fn splitmix(state: &mut u64) -> u64 {
    let out = crate::geometry::splitmix64(*state);
    *state = state.wrapping_add(crate::geometry::SPLITMIX_GAMMA);
    out
}

/// The support camera.json names (a unit normal facing the camera and its
/// offset), with the share of the cloud's valid points on it.
pub fn named_support(cloud: &Cloud, plane: [f64; 4], config: &DetectorConfig) -> Support {
    let normal = Vector3::new(plane[0], plane[1], plane[2]);
    let (mut valid, mut on) = (0usize, 0usize);
    for p in (0..cloud.len())
        .map(|i| cloud.point(i))
        .filter(|p| p.z.is_finite())
    {
        valid += 1;
        on +=
            usize::from((normal.dot(&p.cast::<f64>()) + plane[3]).abs() < config.support_distance);
    }
    Support {
        normal,
        offset: plane[3],
        inlier_fraction: on as f64 / valid.max(1) as f64,
    }
}

/// Points counted between checks whether a RANSAC plane can still win.
const RANSAC_BLOCK: usize = 2048;

/// The dominant plane of the cloud, or None when no plane holds at least
/// `support_min_fraction` of the valid points (then no support is assumed).
pub fn find_support(cloud: &Cloud, config: &DetectorConfig) -> Option<Support> {
    if !config.stages.support {
        return None;
    }
    // Every 4th valid point is plenty for a plane and keeps this fast; kept
    // as three coordinate arrays, the layout the inlier count vectorises on,
    // in the cloud's f32 (widened to f64 where read, exactly: half the
    // memory each of the 200 counts streams through).
    let capacity = cloud.len().div_ceil(4);
    let (mut xs, mut ys, mut zs) = (
        Vec::with_capacity(capacity),
        Vec::with_capacity(capacity),
        Vec::with_capacity(capacity),
    );
    for p in (0..cloud.len())
        .step_by(4)
        .map(|i| cloud.point(i))
        .filter(|p| p.z.is_finite())
    {
        xs.push(p.x);
        ys.push(p.y);
        zs.push(p.z);
    }
    let count = xs.len();
    if count < 3 {
        return None;
    }
    let point = |i: usize| Vector3::new(xs[i], ys[i], zs[i]).cast::<f64>();
    let tol = config.support_distance;
    let mut state = config.support_seed;
    let mut best: Option<(usize, Vector3<f64>, f64)> = None;
    for _ in 0..config.support_iterations {
        let mut pick = || point((splitmix(&mut state) % count as u64) as usize);
        let (a, b, c) = (pick(), pick(), pick());
        let Some(mut n) = (b - a).cross(&(c - a)).try_normalize(1e-9) else {
            continue;
        };
        if n.dot(&a) > 0.0 {
            n = -n; // face the camera
        }
        let d = -n.dot(&a);
        // Counted in blocks; a plane that can no longer beat the best stops
        // early (it would not have been kept: the same planes win).
        let to_beat = best.map_or(0, |(k, _, _)| k + 1);
        let mut inliers = 0usize;
        for start in (0..count).step_by(RANSAC_BLOCK) {
            let end = (start + RANSAC_BLOCK).min(count);
            // A sum of 0s and 1s, not a filter: a loop the compiler vectorises.
            inliers += (xs[start..end]
                .iter()
                .zip(&ys[start..end])
                .zip(&zs[start..end]))
            .map(|((&x, &y), &z)| {
                let (x, y, z) = (f64::from(x), f64::from(y), f64::from(z));
                usize::from((n.x * x + n.y * y + n.z * z + d).abs() < tol)
            })
            .sum::<usize>();
            if inliers + (count - end) < to_beat {
                break;
            }
        }
        if inliers >= to_beat {
            best = Some((inliers, n, d));
        }
    }
    let (on, n, d) = best?;
    if (on as f64) < config.support_min_fraction * count as f64 {
        return None;
    }
    // Least-squares refinement: the plane through the inliers' centroid
    // normal to their direction of least spread.
    let inliers = || (0..count).map(point).filter(|p| (n.dot(p) + d).abs() < tol);
    let (sum, on_plane) = inliers().fold((Vector3::zeros(), 0usize), |(s, k), p| (s + p, k + 1));
    let centroid = sum / on_plane as f64;
    let scatter = inliers().fold(Matrix3::zeros(), |s, p| {
        let q = p - centroid;
        s + q * q.transpose()
    });
    let eig = scatter.symmetric_eigen();
    let k = eig.eigenvalues.imin();
    let mut normal: Vector3<f64> = eig.eigenvectors.column(k).into_owned();
    if normal.dot(&centroid) > 0.0 {
        normal = -normal;
    }
    Some(Support {
        normal,
        offset: -normal.dot(&centroid),
        inlier_fraction: on as f64 / count as f64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensor::Intrinsics;

    /// A tilted table (the plane 0.3 y + z = 1) with two boxes on it, and holes.
    fn scene() -> Cloud {
        let k = Intrinsics::from_fovy(45.0, 200, 150);
        Cloud::of_depths(k, |u, v| {
            let table = 1.0 / (0.3 * (v as f64 - k.cy) / k.fy + 1.0);
            match (u, v) {
                (_, _) if (u * 7 + v * 3) % 23 == 0 => f64::NAN,
                (40..=70, 30..=80) => table - 0.05,
                (120..=160, 60..=100) => table - 0.12 + 0.001 * u as f64,
                _ => table,
            }
        })
    }

    /// The support found is the table: points across it at height 0, a box
    /// top 5 cm above it, and most points on it.
    #[test]
    fn the_support_is_the_table() {
        let cloud = scene();
        let support = find_support(&cloud, &DetectorConfig::default()).expect("a support");
        let p = |u: usize, v: usize| cloud.point(v * cloud.width + u).cast::<f64>();
        for (u, v) in [(5, 5), (190, 140), (100, 20), (10, 145)] {
            assert!(support.height(&p(u, v)).abs() < 1e-3, "({u}, {v})");
        }
        assert!((support.height(&p(55, 50)) - 0.05).abs() < 0.01);
        assert!(support.inlier_fraction > 0.6);
    }
}
