//! The handle's local frame and the box queries every criterion is built on.

use super::cloud::{Cloud, RUN};
use nalgebra::Vector3;
use wide::f64x4;

/// Pixels a box query tests side by side.
const LANES: usize = 4;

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
    let grid = SampleGrid::new(frame, b, step);
    let mut hidden = 0usize;
    grid.count_unseen(cloud, margin, |unseen, _| {
        hidden += unseen;
        true
    });
    hidden as f64 / grid.len() as f64
}

/// Whether boxes that differ only in their extent along a (columns side by
/// side) are more than a share unseen, as [`unseen_fraction`] would say,
/// sampling each only until the answer is certain; the grid along f and n
/// is made once for all.
pub struct UnseenColumns {
    grid: SampleGrid,
    step: f64,
}

impl UnseenColumns {
    /// The columns of `b` (its extent along a is each column's own).
    pub fn new(frame: &HandleFrame, b: &LocalBox, step: f64) -> UnseenColumns {
        UnseenColumns {
            grid: SampleGrid::new(frame, b, step),
            step,
        }
    }

    /// Whether the column [alpha.0, alpha.1] along a is more than `share` unseen.
    pub fn exceeds(&mut self, cloud: &Cloud, alpha: (f64, f64), margin: f64, share: f64) -> bool {
        let grid = &mut self.grid;
        (grid.b.lo.x, grid.b.hi.x) = alpha;
        grid.n[0] = cells(alpha.0, alpha.1, self.step);
        let total = grid.len();
        // The fewest hidden cells whose share exceeds `share` (total + 1: no
        // count does): the share grows with the count, so a bisection finds it
        // and the loop compares counts, not quotients.
        let exceeds = |hidden: usize| hidden as f64 / total as f64 > share;
        let (mut lo, mut hi) = (0usize, total + 1);
        while lo < hi {
            let mid = (lo + hi) / 2;
            if exceeds(mid) {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        let enough = lo;
        let (mut hidden, mut left) = (0usize, total);
        let mut verdict = None;
        grid.count_unseen(cloud, margin, |unseen, cells| {
            left -= cells;
            hidden += unseen;
            if hidden >= enough {
                verdict = Some(true);
            } else if hidden + left < enough {
                verdict = Some(false);
            }
            verdict.is_none()
        });
        verdict.unwrap_or(hidden >= enough)
    }
}

/// Cells of about `step` along [lo, hi]: at least one.
fn cells(lo: f64, hi: f64, step: f64) -> usize {
    (((hi - lo) / step).ceil() as usize).max(1)
}

/// The cell centres of a grid of about `step` m over a box, in camera
/// coordinates: `to_camera`'s terms per grid line, summed in its order (the
/// same point to the bit as `to_camera` of the cell's local centre).
struct SampleGrid {
    frame: HandleFrame,
    b: LocalBox,
    /// Cells along a, f and n.
    n: [usize; 3],
    /// The terms along n, [`LANES`] cells a group (x, y, z lanes); the last
    /// group repeats its last cell.
    along_n: Vec<[f64x4; 3]>,
}

impl SampleGrid {
    fn new(frame: &HandleFrame, b: &LocalBox, step: f64) -> SampleGrid {
        let n = [0, 1, 2].map(|k| cells(b.lo[k], b.hi[k], step));
        let mut grid = SampleGrid {
            frame: *frame,
            b: *b,
            n,
            along_n: Vec::with_capacity(n[2].div_ceil(LANES)),
        };
        for g in 0..n[2].div_ceil(LANES) {
            let at: [f64; LANES] =
                std::array::from_fn(|l| grid.at(2, (g * LANES + l).min(n[2] - 1)));
            let lanes = [0, 1, 2].map(|c| f64x4::from(at.map(|t| frame.normal[c] * t)));
            grid.along_n.push(lanes);
        }
        grid
    }

    /// The local coordinate along axis `k` of cell `i`'s centre.
    fn at(&self, k: usize, i: usize) -> f64 {
        let b = &self.b;
        b.lo[k] + (b.hi[k] - b.lo[k]) * (i as f64 + 0.5) / self.n[k] as f64
    }

    fn len(&self) -> usize {
        self.n.iter().product()
    }

    /// Calls `visit` with how many cell centres of each group lie more than
    /// `margin` m behind the reading at their pixel (nearest pixel centre),
    /// and how many cells the group has: a along the outer loop, n the inner,
    /// [`LANES`] cells along n a group, until `visit` returns false. A centre
    /// outside the image, at a pixel with no reading, or at or behind the
    /// camera is seen.
    fn count_unseen(
        &self,
        cloud: &Cloud,
        margin: f64,
        mut visit: impl FnMut(usize, usize) -> bool,
    ) {
        let k = &cloud.intrinsics;
        let [fx, fy, cx, cy] = [k.fx, k.fy, k.cx, k.cy].map(f64x4::splat);
        let (near, margin) = (f64x4::splat(1e-3), f64x4::splat(margin));
        let frame = &self.frame;
        for i in 0..self.n[0] {
            let a = frame.center + frame.closing * self.at(0, i);
            for j in 0..self.n[1] {
                let af = a + frame.finger * self.at(1, j);
                for (g, nu) in self.along_n.iter().enumerate() {
                    // The centres `af + nu` and their pixels' coordinates,
                    // `f p.x / p.z + c` as one centre at a time has it.
                    let p = [0, 1, 2].map(|c| f64x4::splat(af[c]) + nu[c]);
                    let (in_u, u) = nearest_lanes(fx * p[0] / p[2] + cx, cloud.width);
                    let (in_v, v) = nearest_lanes(fy * p[1] / p[2] + cy, cloud.height);
                    let looked_up = p[2].simd_gt(near) & in_u & in_v;
                    // Always in the image (a lane outside has index 0); the
                    // mask drops what a lane outside read.
                    let reading: [f64; LANES] =
                        std::array::from_fn(|l| f64::from(cloud.depth[v[l] * cloud.width + u[l]]));
                    let reading = f64x4::from(reading);
                    let unseen = looked_up & reading.is_finite() & p[2].simd_gt(reading + margin);
                    let cells = (self.n[2] - g * LANES).min(LANES);
                    let hidden = (unseen.to_bitmask() & ((1 << cells) - 1)).count_ones();
                    if !visit(hidden as usize, cells) {
                        return;
                    }
                }
            }
        }
    }
}

/// `x.round()` (halves away from zero) in each lane as an index below `n`:
/// whether it is in [0, n) (a lane mask), and the index (0 in a lane
/// outside). Computed by truncation, whose remainder is exact, because
/// `round` is a library call on this target and this is the hot loop.
#[inline]
fn nearest_lanes(x: f64x4, n: usize) -> (f64x4, [usize; LANES]) {
    let inside = x.simd_gt(f64x4::splat(-0.5)) & x.simd_lt(f64x4::splat(n as f64 - 0.5));
    let t = x.trunc(); // towards zero: -0 for x in (-0.5, 0)
    let index = t + ((x - t).simd_ge(f64x4::splat(0.5)) & f64x4::ONE);
    (inside, (inside & index).to_array().map(|i| i as usize))
}

/// How many cloud points inside a box pass `test` (on their local coordinates).
pub fn count_in_box(
    cloud: &Cloud,
    frame: &HandleFrame,
    b: &LocalBox,
    test: impl Fn(&Vector3<f64>) -> bool,
) -> usize {
    let mut count = 0;
    for_each_in_box(cloud, frame, b, |_, q| count += usize::from(test(&q)));
    count
}

/// Every cloud point inside a box: its pixel index and local coordinates.
pub fn pixels_in_box(
    cloud: &Cloud,
    frame: &HandleFrame,
    b: &LocalBox,
) -> Vec<(usize, Vector3<f64>)> {
    let mut inside = Vec::new();
    for_each_in_box(cloud, frame, b, |i, q| inside.push((i, q)));
    inside
}

/// Calls `visit` with the pixel index and local coordinates of every cloud
/// point inside a box, in pixel order.
pub fn for_each_in_box(
    cloud: &Cloud,
    frame: &HandleFrame,
    b: &LocalBox,
    mut visit: impl FnMut(usize, Vector3<f64>),
) {
    let (u0, v0, u1, v1) = image_bounds(cloud, frame, b);
    if u0 >= u1 {
        // Wholly beside the image: no run to search (the run range below
        // would still hold a row's last run, with no pixel of it in range).
        return;
    }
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
    // A point in the box lies between its nearest and farthest corner's
    // depth (the margin covers the rounding of the local coordinates).
    let (z_lo, z_hi) = b
        .corners()
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), c| {
            let z = frame.to_camera(*c).z;
            (lo.min(z), hi.max(z))
        });
    let (z_lo, z_hi) = (z_lo - 1e-6, z_hi + 1e-6);
    // The three axes in lanes 0-2 (lane 3 never rules a run out).
    let axes = |x: Vector3<f64>, rest: f64| f64x4::from([x[0], x[1], x[2], rest]);
    let (b_lanes, d_lanes) = (axes(b_step, 0.0), axes(d, 0.0));
    let (lo_lanes, hi_lanes) = (axes(b.lo, f64::MIN), axes(b.hi, f64::MAX));
    for v in v0..v1 {
        let a0 = rows * Vector3::new((u0 as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0);
        let a_lanes = axes(a0, 0.0);
        let row = v * cloud.width;
        for run in u0 / RUN..u1.div_ceil(RUN) {
            let (near, far) = cloud.runs.at(v, run);
            if (far as f64) < z_lo || (near as f64) > z_hi {
                continue;
            }
            let (first, end) = ((run * RUN).max(u0), ((run + 1) * RUN).min(u1));
            // Each pixel's local coordinates are rounded sums and products
            // of terms that lie between those of the run's end pixels and
            // its depth range: rounding is monotone, so the same sums and
            // products of those bounds bound the pixels' (to the bit), and
            // a run they put outside the box holds no point in it.
            let at = |u: usize| a_lanes + b_lanes * f64x4::splat((u - u0) as f64);
            let (g1, g2) = (at(first), at(end - 1));
            let (g_lo, g_hi) = (g1.min(g2), g1.max(g2));
            let (z_near, z_far) = (f64x4::splat(near as f64), f64x4::splat(far as f64));
            let corners = [g_lo * z_near, g_lo * z_far, g_hi * z_near, g_hi * z_far];
            let lowest = corners.iter().fold(corners[0], |m, &c| m.min(c)) - d_lanes;
            let highest = corners.iter().fold(corners[0], |m, &c| m.max(c)) - d_lanes;
            if (highest.simd_lt(lo_lanes) | lowest.simd_gt(hi_lanes)).any() {
                continue;
            }
            for start in (first..end).step_by(LANES) {
                let lanes = (end - start).min(LANES);
                // A whole group is one load; one cut short repeats its last pixel.
                let z: [f32; LANES] = match cloud.depth.get(row + start..row + start + LANES) {
                    Some(group) if lanes == LANES => group.try_into().expect("a lane group"),
                    _ => std::array::from_fn(|l| cloud.depth[row + start + l.min(lanes - 1)]),
                };
                let z = f64x4::from(z.map(f64::from));
                let offset: [f64; LANES] = std::array::from_fn(|l| (start + l - u0) as f64);
                let offset = f64x4::from(offset);
                // `(a0 + b_step * offset) * z - d`, per axis, as one pixel at a time has it.
                let q = [0, 1, 2].map(|k| {
                    (f64x4::splat(a0[k]) + f64x4::splat(b_step[k]) * offset) * z
                        - f64x4::splat(d[k])
                });
                // A pixel with no reading (NaN) is in no box.
                let mut within = z.is_finite();
                for (k, qk) in q.iter().enumerate() {
                    within = within
                        & qk.simd_ge(f64x4::splat(b.lo[k]))
                        & qk.simd_le(f64x4::splat(b.hi[k]));
                }
                let mask = within.to_bitmask() & ((1 << lanes) - 1);
                if mask != 0 {
                    let q = q.map(|qk| qk.to_array());
                    for l in (0..lanes).filter(|l| mask & (1 << l) != 0) {
                        visit(row + start + l, Vector3::new(q[0][l], q[1][l], q[2][l]));
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensor::Intrinsics;

    /// A 320 x 240 cloud: a tilted table 0.7 m away, a box top 0.55 m away,
    /// a hole, and a step seen across a shadow.
    fn cloud() -> Cloud {
        Cloud::of_depths(Intrinsics::from_fovy(45.0, 320, 240), |u, v| match (u, v) {
            (100..160, 80..150) => 0.55,
            (160..163, 80..150) | (250..270, 20..40) => f64::NAN,
            _ => 0.7 + 0.0004 * v as f64,
        })
    }

    /// Handle frames looking down at the scene from several tilts.
    fn frames() -> Vec<HandleFrame> {
        [0.0f64, 0.3, -0.5, 1.2]
            .iter()
            .map(|&tilt| {
                let normal = Vector3::new(tilt.sin() * 0.6, tilt.sin() * 0.8, -tilt.cos());
                let closing = normal.cross(&Vector3::new(0.3, -1.0, 0.2)).normalize();
                HandleFrame {
                    center: Vector3::new(-0.01, 0.005, 0.56),
                    closing,
                    finger: normal.cross(&closing),
                    normal,
                }
            })
            .collect()
    }

    fn boxes() -> Vec<LocalBox> {
        vec![
            LocalBox::new((0.02, 0.04), (-0.01, 0.01), (-0.05, 0.05)),
            LocalBox::new((-0.1, 0.1), (-0.03, 0.03), (0.0, 0.065)),
            LocalBox::new((-0.2, 0.2), (-0.2, 0.2), (-0.3, 0.01)),
            LocalBox::new((-0.005, 0.005), (-0.005, 0.005), (-0.2, -0.1)),
        ]
    }

    #[test]
    fn a_box_query_finds_the_points_a_scan_of_every_pixel_finds() {
        let cloud = cloud();
        let mut found_any = false;
        for frame in frames() {
            for b in boxes() {
                let found = pixels_in_box(&cloud, &frame, &b);
                found_any |= !found.is_empty();
                let order: Vec<usize> = found.iter().map(|&(i, _)| i).collect();
                assert!(order.windows(2).all(|w| w[0] < w[1]), "not in pixel order");
                let eps = 1e-9;
                let shrunk = LocalBox {
                    lo: b.lo.add_scalar(eps),
                    hi: b.hi.add_scalar(-eps),
                };
                for (i, p) in (0..cloud.len()).map(|i| (i, cloud.point(i))) {
                    if !p.z.is_finite() {
                        continue;
                    }
                    let q = frame.local(p.cast::<f64>());
                    if shrunk.contains(&q) {
                        assert!(order.binary_search(&i).is_ok(), "pixel {i} missed");
                    }
                }
                let grown = LocalBox {
                    lo: b.lo.add_scalar(-eps),
                    hi: b.hi.add_scalar(eps),
                };
                for (i, q) in &found {
                    assert!(grown.contains(q), "pixel {i} outside the box");
                    let p = cloud.point(*i).cast::<f64>();
                    assert!((frame.local(p) - q).norm() < 1e-6, "pixel {i}: {q}");
                }
            }
        }
        assert!(found_any);
    }

    /// A box that projects wholly beside the image, on an image whose
    /// width is no whole number of runs: nothing in it, and no panic.
    #[test]
    fn a_box_beside_the_image_holds_nothing() {
        let cloud = Cloud::of_depths(Intrinsics::from_fovy(45.0, 200, 150), |_, _| 0.7);
        assert_ne!(cloud.width % RUN, 0);
        let normal = -Vector3::z();
        let frame = |x: f64| HandleFrame {
            center: Vector3::new(x, 0.0, 0.7),
            closing: Vector3::x(),
            finger: normal.cross(&Vector3::x()),
            normal,
        };
        let b = LocalBox::new((-0.01, 0.01), (-0.01, 0.01), (-0.01, 0.01));
        for x in [-2.0, 2.0] {
            let (u0, _, u1, _) = image_bounds(&cloud, &frame(x), &b);
            assert_eq!(u0, u1);
            assert!(pixels_in_box(&cloud, &frame(x), &b).is_empty());
        }
        // The same box in view holds the plane's points.
        assert!(!pixels_in_box(&cloud, &frame(0.0), &b).is_empty());
    }

    #[test]
    fn the_unseen_test_stops_with_the_verdict_of_the_whole_fraction() {
        let cloud = cloud();
        let mut shares_seen = Vec::new();
        for frame in frames() {
            for b in boxes() {
                let fraction = unseen_fraction(&cloud, &frame, &b, 0.005, 0.01);
                shares_seen.push(fraction);
                // Columns made for another extent along a, then moved to b's.
                let elsewhere =
                    LocalBox::new((b.hi.x, b.hi.x + 0.013), (b.lo.y, b.hi.y), (b.lo.z, b.hi.z));
                let mut columns = UnseenColumns::new(&frame, &elsewhere, 0.005);
                for share in [0.0, 0.1, 0.25, fraction, 0.5, 0.99] {
                    assert_eq!(
                        columns.exceeds(&cloud, (b.lo.x, b.hi.x), 0.01, share),
                        fraction > share,
                        "fraction {fraction}, share {share}"
                    );
                }
            }
        }
        // Both verdicts occur.
        assert!(shares_seen.iter().any(|&f| f > 0.25));
        assert!(shares_seen.iter().any(|&f| f <= 0.25));
    }

    /// The unseen share, cell by cell as its definition says: the cell
    /// centre in camera coordinates, its nearest pixel, the reading there.
    #[test]
    fn the_unseen_share_is_that_of_the_cell_centres_behind_the_readings() {
        let cloud = cloud();
        let k = &cloud.intrinsics;
        let step = 0.005;
        let mut shares = Vec::new();
        for frame in frames() {
            for b in boxes() {
                for margin in [0.0, 0.01] {
                    let n =
                        [0, 1, 2].map(|a| (((b.hi[a] - b.lo[a]) / step).ceil() as usize).max(1));
                    let at = |a: usize, i: usize| {
                        b.lo[a] + (b.hi[a] - b.lo[a]) * (i as f64 + 0.5) / n[a] as f64
                    };
                    let mut hidden = 0usize;
                    for i in 0..n[0] {
                        for j in 0..n[1] {
                            for l in 0..n[2] {
                                let p = frame.to_camera(Vector3::new(at(0, i), at(1, j), at(2, l)));
                                let [u, v] = k.pixel(&p).map(f64::round);
                                let inside = u >= 0.0
                                    && v >= 0.0
                                    && u < cloud.width as f64
                                    && v < cloud.height as f64;
                                if p.z > 1e-3 && inside {
                                    let reading =
                                        cloud.depth[v as usize * cloud.width + u as usize] as f64;
                                    hidden +=
                                        usize::from(reading.is_finite() && p.z > reading + margin);
                                }
                            }
                        }
                    }
                    let expected = hidden as f64 / n.iter().product::<usize>() as f64;
                    let share = unseen_fraction(&cloud, &frame, &b, step, margin);
                    assert_eq!(share, expected, "margin {margin}");
                    shares.push(share);
                }
            }
        }
        assert!(shares.iter().any(|&s| s > 0.0 && s < 1.0), "{shares:?}");
    }

    #[test]
    fn the_nearest_lanes_round_halves_away_from_zero_as_round_does() {
        let n = 640;
        let reference = |x: f64| {
            let r = x.round();
            (r >= 0.0 && r < n as f64).then_some(r as usize)
        };
        let tricky = [
            -1.0,
            -0.5,
            -0.49999999999999994,
            -0.0,
            0.0,
            0.49999999999999994,
            0.5,
            1.5,
            2.5,
            638.5,
            639.0,
            639.4999999999999,
            639.5,
            1e300,
            -1e300,
            f64::NAN,
        ];
        let xs: Vec<f64> = tricky
            .into_iter()
            .chain((0..20000).map(|k| -3.0 + k as f64 * 0.0323))
            .collect();
        // Each value in each lane, beside others.
        for (k, &x) in xs.iter().enumerate() {
            for lane in 0..LANES {
                let mut lanes = [0.0, -7.0, 300.5, f64::NAN];
                lanes[lane] = x;
                let (inside, index) = nearest_lanes(f64x4::from(lanes), n);
                let inside = inside.to_bitmask() & (1 << lane) != 0;
                assert_eq!(inside.then_some(index[lane]), reference(x), "{x} ({k})");
                if !inside {
                    assert_eq!(index[lane], 0);
                }
            }
        }
    }
}
