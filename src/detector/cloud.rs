//! The input (paper, "Segment the cloud into patches"): the organized
//! cloud from depth and K, with per-pixel normals and curvature from the
//! organized neighbourhood, never mixing points across a depth discontinuity.

use super::config::{DetectorConfig, Roi};
#[cfg(test)]
use crate::geometry::eigen::Symmetric3;
use crate::geometry::eigen::{Symmetric3f64x4, Symmetric3x8};
use crate::sensor::{Frame, Intrinsics};
use nalgebra::Vector3;
use wide::{f32x8, f64x4};

/// The organized point cloud of a frame and its differential geometry.
#[derive(Clone, Debug)]
pub struct Cloud {
    pub width: usize,
    pub height: usize,
    pub intrinsics: Intrinsics,
    /// The camera-frame points' x and y (m), one array each (see [`Cloud::point`]);
    /// NaN where there is no reading.
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    /// The points' z: what box queries, region growing and depth edges read alone.
    pub depth: Vec<f32>,
    /// Unit normals facing the camera; NaN where undefined.
    pub normals: Vec<Vector3<f32>>,
    /// lambda_min / (lambda_0 + lambda_1 + lambda_2) of the local scatter; NaN where undefined.
    pub curvature: Vec<f32>,
    /// The depth range of each short run of every row, for box queries.
    pub runs: DepthRuns,
}

/// Pixels in a run of [`DepthRuns`].
pub const RUN: usize = 16;

/// Per run of [`RUN`] pixels of a row (row v's run r: pixels [r RUN, (r + 1) RUN)),
/// the nearest and farthest reading's depth z (m); (inf, -inf) where the
/// run has none. A box query skips the runs whose depths the box cannot reach.
#[derive(Clone, Debug)]
pub struct DepthRuns {
    per_row: usize,
    range: Vec<(f32, f32)>,
}

impl DepthRuns {
    /// The runs of these depths (row-major, `width` a row; NaN: no reading).
    pub fn new(depth: &[f32], width: usize) -> DepthRuns {
        let per_row = width.div_ceil(RUN);
        let range = depth
            .chunks(width.max(1))
            .flat_map(|row| {
                row.chunks(RUN).map(|run| {
                    run.iter()
                        .filter(|z| z.is_finite())
                        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &z| {
                            (lo.min(z), hi.max(z))
                        })
                })
            })
            .collect();
        DepthRuns { per_row, range }
    }

    /// The depth range of run `run` of row `v`.
    pub fn at(&self, v: usize, run: usize) -> (f32, f32) {
        self.range[v * self.per_row + run]
    }
}

impl Cloud {
    /// A cloud with depth `depth(u, v)` (m; NaN: no reading) at each pixel
    /// and no normals: the box queries' input in tests.
    #[cfg(test)]
    pub(crate) fn of_depths(k: Intrinsics, depth: impl Fn(usize, usize) -> f64) -> Cloud {
        let (w, h) = (k.width as usize, k.height as usize);
        let point = |i: usize| {
            let (u, v) = (i % w, i / w);
            let z = depth(u, v);
            [
                ((u as f64 - k.cx) / k.fx * z) as f32,
                ((v as f64 - k.cy) / k.fy * z) as f32,
                z as f32,
            ]
        };
        let xyz = [0, 1, 2].map(|c| (0..w * h).map(|i| point(i)[c]).collect());
        let none = vec![Vector3::repeat(f32::NAN); w * h];
        Cloud::new((w, h), k, xyz, none, vec![f32::NAN; w * h])
    }

    /// A cloud of these points (x, y, z arrays), normals and curvatures
    /// (row-major, `width` a row).
    pub fn new(
        (width, height): (usize, usize),
        intrinsics: Intrinsics,
        [x, y, depth]: [Vec<f32>; 3],
        normals: Vec<Vector3<f32>>,
        curvature: Vec<f32>,
    ) -> Cloud {
        Cloud {
            width,
            height,
            intrinsics,
            runs: DepthRuns::new(&depth, width),
            x,
            y,
            depth,
            normals,
            curvature,
        }
    }

    /// Pixels (valid or not): width x height.
    pub fn len(&self) -> usize {
        self.depth.len()
    }

    pub fn is_empty(&self) -> bool {
        self.depth.is_empty()
    }

    /// The camera-frame point of pixel `i` (m); NaN where there is no reading.
    #[inline]
    pub fn point(&self, i: usize) -> Vector3<f32> {
        Vector3::new(self.x[i], self.y[i], self.depth[i])
    }

    pub fn is_valid(&self, i: usize) -> bool {
        self.depth[i].is_finite()
    }
    pub fn has_normal(&self, i: usize) -> bool {
        self.normals[i].x.is_finite()
    }
    pub fn valid_points(&self) -> usize {
        self.depth.iter().filter(|z| z.is_finite()).count()
    }
}

/// Whether two depths lie on one surface: |z1 - z2| <= ratio * min(z1, z2).
#[inline]
pub fn same_surface(z1: f32, z2: f32, ratio: f32) -> bool {
    (z1 - z2).abs() <= ratio * z1.min(z2)
}

/// Rows of the summed-area table of the 10 moments of the valid points
/// (count, x, y, z, and the 6 products), computed down the image and kept
/// for the last `kept` rows only: the band that windows around the current
/// row reach (a ring of a few hundred kilobytes, not the whole table).
struct MomentRows<'a> {
    columns: &'a Columns,
    width: usize,
    kept: usize,
    /// Table rows [computed - kept, computed), row s at (s % kept) * stride.
    ring: Vec<[f64; 10]>,
    /// How many table rows exist so far (table row s sums image rows < s).
    computed: usize,
}

impl<'a> MomentRows<'a> {
    fn new(columns: &'a Columns, width: usize, kept: usize) -> MomentRows<'a> {
        let stride = width + 1;
        MomentRows {
            columns,
            width,
            kept,
            ring: vec![[0.0; 10]; stride * kept],
            computed: 1,
        }
    }

    /// Computes table rows up to `row` inclusive.
    fn advance_to(&mut self, row: usize) {
        let (w, stride) = (self.width, self.width + 1);
        while self.computed <= row {
            let s = self.computed;
            let (above, at) = ((s - 1) % self.kept * stride, s % self.kept * stride);
            let mut sum = [0.0f64; 10];
            self.ring[at] = [0.0; 10];
            for u in 0..w {
                let j = (s - 1) * w + u;
                let z = self.columns.z[j];
                if z.is_finite() {
                    let (x, y) = (self.columns.x[j] as f64, self.columns.y[j] as f64);
                    let z = z as f64;
                    let m = [1.0, x, y, z, x * x, x * y, x * z, y * y, y * z, z * z];
                    for k in 0..10 {
                        sum[k] += m[k];
                    }
                }
                let prev = self.ring[above + u + 1];
                let cell = &mut self.ring[at + u + 1];
                for k in 0..10 {
                    cell[k] = prev[k] + sum[k];
                }
            }
            self.computed += 1;
        }
    }

    /// Moments over pixels [u0, u1) x [v0, v1); table rows v0 and v1 must be kept.
    fn window(&self, u0: usize, v0: usize, u1: usize, v1: usize) -> [f64; 10] {
        debug_assert!(v1 < self.computed && v0 + self.kept >= self.computed);
        let stride = self.width + 1;
        let (top, bottom) = (v0 % self.kept * stride, v1 % self.kept * stride);
        let (a, b, c, d) = (
            &self.ring[top + u0],
            &self.ring[top + u1],
            &self.ring[bottom + u0],
            &self.ring[bottom + u1],
        );
        std::array::from_fn(|k| d[k] - b[k] - c[k] + a[k])
    }
}

/// Scatter matrix of the points the moments sum (m[0] > 0).
#[cfg(test)]
fn covariance(m: &[f64; 10]) -> Symmetric3 {
    let inv = 1.0 / m[0];
    let (x, y, z) = (m[1] * inv, m[2] * inv, m[3] * inv);
    Symmetric3 {
        xx: m[4] * inv - x * x,
        xy: m[5] * inv - x * y,
        xz: m[6] * inv - x * z,
        yy: m[7] * inv - y * y,
        yz: m[8] * inv - y * z,
        zz: m[9] * inv - z * z,
    }
}

/// The point counts and scatter matrices of four neighbourhoods' moments
/// (`moment(k)`: moment k of each), side by side: per lane, 1 / N, the
/// means, and the second moments over N less the means' products.
fn covariance_lanes(moment: impl Fn(usize) -> f64x4) -> (f64x4, Symmetric3f64x4) {
    let n = moment(0);
    let inv = f64x4::ONE / n;
    let (x, y, z) = (moment(1) * inv, moment(2) * inv, moment(3) * inv);
    let cov = Symmetric3f64x4 {
        xx: moment(4) * inv - x * x,
        xy: moment(5) * inv - x * y,
        xz: moment(6) * inv - x * z,
        yy: moment(7) * inv - y * y,
        yz: moment(8) * inv - y * z,
        zz: moment(9) * inv - z * z,
    };
    (n, cov)
}

/// Pixels whose normals are solved together, one per f32 lane.
const BATCH: usize = 8;

/// Up to [`BATCH`] pixels of a row waiting for their normals.
#[derive(Default)]
struct Batch {
    len: usize,
    pixel: [usize; BATCH],
    point: [Vector3<f32>; BATCH],
    /// Their neighbourhoods' moments (pixel-major: stored as each window's
    /// sums come, whole; moment-major stores stalled the loads that follow).
    moments: [[f64; 10]; BATCH],
}

impl Batch {
    fn push(
        &mut self,
        u: usize,
        at: Vector3<f32>,
        moments: [f64; 10],
        normals: &mut [Vector3<f32>],
        curvature: &mut [f32],
    ) {
        (self.pixel[self.len], self.point[self.len]) = (u, at);
        self.moments[self.len] = moments;
        self.len += 1;
        if self.len == BATCH {
            self.flush(normals, curvature);
        }
    }

    /// Each pixel's normal (facing the camera at the origin) and curvature:
    /// the smallest eigenvector and eigenvalue of its scatter scaled to trace
    /// 1, where the neighbourhood can have one (at least six points with a
    /// positive, finite spread).
    fn flush(&mut self, normals: &mut [Vector3<f32>], curvature: &mut [f32]) {
        if self.len == 0 {
            return;
        }
        // Empty lanes solve a copy of the first.
        let first = self.moments[0];
        self.moments[self.len..].fill(first);
        let groups = [0, 4].map(|first| {
            covariance_lanes(|k| f64x4::from(std::array::from_fn(|l| self.moments[first + l][k])))
        });
        let zero = f64x4::ZERO;
        let spread = groups.iter().enumerate().fold(0u32, |mask, (g, (n, cov))| {
            let trace = cov.trace();
            let spread = !n.simd_lt(f64x4::splat(6.0)) & trace.simd_gt(zero) & trace.is_finite();
            mask | spread.to_bitmask() << (4 * g)
        });
        let (smallest, vector) =
            Symmetric3x8::of_unit_trace([&groups[0].1, &groups[1].1]).smallest_eigenpair();
        let (smallest, vector) = (smallest.to_array(), vector.map(|c| c.to_array()));
        for l in (0..self.len).filter(|l| spread & (1 << l) != 0) {
            let mut n = Vector3::new(vector[0][l], vector[1][l], vector[2][l]);
            let u = self.pixel[l];
            if n.x.is_finite() {
                if n.dot(&self.point[l]) > 0.0 {
                    n = -n;
                }
                normals[u] = n;
                curvature[u] = smallest[l].max(0.0);
            }
        }
        self.len = 0;
    }
}

/// Standard error (rad) of the normal a plane fit to these moments gives:
/// sqrt(lambda_min / (N lambda_mid)), the residual against the narrower
/// in-plane spread; infinite where there are too few points to fit.
#[cfg(test)]
fn normal_error(m: &[f64; 10]) -> f64 {
    let n = m[0];
    if n < 6.0 {
        return f64::INFINITY;
    }
    let cov = covariance(m);
    let min = cov.smallest_eigenvalue();
    let mid = cov.middle_eigenvalue(min);
    if mid <= 0.0 {
        return f64::INFINITY;
    }
    (min.max(0.0) / (n * mid)).sqrt()
}

/// Per lane, whether the normal error (sqrt(lambda_min / (N lambda_mid)),
/// the residual against the narrower in-plane spread; infinite where there
/// are too few points to fit) of four neighbourhoods' moments exceeds
/// `max_error`: the scalar steps in f64 lanes, the same operations each (a
/// test holds it to the scalar `normal_error`).
fn too_uncertain(m: &[[f64; 10]; 4], max_error: f64) -> [bool; 4] {
    let (n, cov) = covariance_lanes(|k| f64x4::from(std::array::from_fn(|l| m[l][k])));
    let min = cov.smallest_eigenvalue();
    let mid = cov.middle_eigenvalue(min);
    let error = (min.max(f64x4::ZERO) / (n * mid)).sqrt();
    let infinite = n.simd_lt(f64x4::splat(6.0)) | mid.simd_le(f64x4::ZERO);
    let error = infinite.bitselect(f64x4::splat(f64::INFINITY), error);
    let over = error.simd_gt(f64x4::splat(max_error)).to_bitmask();
    std::array::from_fn(|l| over & (1 << l) != 0)
}

/// A window of pixels [u0, u1) x [v0, v1).
type Window = (usize, usize, usize, usize);

/// An explicit sum to take: the window, and the point whose surface it keeps.
#[derive(Clone, Copy, Debug)]
struct OnSurface {
    window: Window,
    at: Vector3<f32>,
}

/// Up to four pixels next to a discontinuity whose small window's normal
/// may be too uncertain, decided together: those that are get the full window.
#[derive(Default)]
struct Doubtful {
    len: usize,
    pixel: [usize; 4],
    point: [Vector3<f32>; 4],
    /// The full window.
    window: [Window; 4],
    /// The small window's moments.
    moments: [[f64; 10]; 4],
}

/// What deciding a [`Doubtful`] pixel needs: the points, image width, surface
/// ratio and the error a small window's normal may have.
struct Explicit<'a> {
    columns: &'a Columns,
    width: usize,
    ratio: f32,
    max_error: f64,
}

impl Doubtful {
    fn push(
        &mut self,
        (u, at): (usize, Vector3<f32>),
        window: Window,
        moments: [f64; 10],
        sums: &Explicit,
        (batch, normals, curvature): (&mut Batch, &mut [Vector3<f32>], &mut [f32]),
    ) {
        let k = self.len;
        (self.pixel[k], self.point[k], self.window[k]) = (u, at, window);
        self.moments[k] = moments;
        self.len += 1;
        if self.len == 4 {
            self.decide(sums, (batch, normals, curvature));
        }
    }

    fn decide(
        &mut self,
        sums: &Explicit,
        (batch, normals, curvature): (&mut Batch, &mut [Vector3<f32>], &mut [f32]),
    ) {
        if self.len == 0 {
            return;
        }
        // Empty lanes decide a copy of the first.
        let lanes = std::array::from_fn(|l| self.moments[if l < self.len { l } else { 0 }]);
        let over = too_uncertain(&lanes, sums.max_error);
        let mut full = [OnSurface {
            window: (0, 0, 0, 0),
            at: Vector3::zeros(),
        }; 4];
        let mut count = 0;
        for l in (0..self.len).filter(|&l| over[l]) {
            full[count] = OnSurface {
                window: self.window[l],
                at: self.point[l],
            };
            count += 1;
        }
        let mut full_moments = [[0.0; 10]; 4];
        sums.columns.moments_on_surfaces(
            sums.width,
            sums.ratio,
            &full[..count],
            &mut full_moments[..count],
        );
        let mut taken = full_moments.iter();
        for (l, &over) in over.iter().enumerate().take(self.len) {
            let m = if over {
                *taken.next().expect("one full window per uncertain pixel")
            } else {
                self.moments[l]
            };
            batch.push(self.pixel[l], self.point[l], m, normals, curvature);
        }
        self.len = 0;
    }
}

/// A row's pixels next to a discontinuity, their small windows' sums taken
/// together once the row is scanned: the pixel, its point, and its full
/// window where the small one's normal may be too uncertain.
#[derive(Default)]
struct NearEdges {
    pixels: Vec<(usize, Vector3<f32>, Option<Window>)>,
    small: Vec<OnSurface>,
    moments: Vec<[f64; 10]>,
}

/// Builds the cloud and its normals. Windows wholly on one surface (no
/// break between consecutive readings inside) use the summed-area table
/// (O(1) a pixel); windows across a discontinuity fall back to an explicit
/// sum over the neighbours on the centre's surface.
pub fn build_cloud(frame: &Frame, config: &DetectorConfig) -> Cloud {
    build_cloud_on(frame, config, false)
}

/// [`build_cloud`], its rows spread over rayon's current pool when
/// `parallel`: the same cloud either way.
pub(crate) fn build_cloud_on(frame: &Frame, config: &DetectorConfig, parallel: bool) -> Cloud {
    let (w, h) = (frame.width() as usize, frame.height() as usize);
    let k = &frame.intrinsics;
    let columns = Columns::back_projected(frame, config.roi.as_ref());
    let ratio = config.discontinuity_ratio;
    let breaks = Breaks::new(&columns.z, w, h, ratio);
    // The neighbourhood spans `normal_radius` metres on the surface, whatever the range.
    let (r_min, r_max) = (2usize, config.normal_max_radius_px.max(2));
    let radii = Radii::new(config.normal_radius * k.fx, r_min, r_max);
    let sums = Explicit {
        columns: &columns,
        width: w,
        ratio,
        max_error: (config.edge_normal_error_deg as f64).to_radians(),
    };
    // One row: each pixel's moments, then the normals four pixels at a time.
    let row = |v: usize,
               (moments, near): (&mut MomentRows, &mut NearEdges),
               normals: &mut [Vector3<f32>],
               curvature: &mut [f32]| {
        moments.advance_to((v + r_max + 1).min(h));
        let mut batch = Batch::default();
        near.pixels.clear();
        near.small.clear();
        for u in 0..w {
            let i = v * w + u;
            let p = columns.point(i);
            if !p.z.is_finite() {
                continue;
            }
            let r = radii.at(p.z);
            let (v0, v1) = (v.saturating_sub(r), (v + r + 1).min(h));
            let (u0, u1) = (u.saturating_sub(r), (u + r + 1).min(w));
            if breaks.none_in(u0, v0, u1, v1) {
                batch.push(u, p, moments.window(u0, v0, u1, v1), normals, curvature);
                continue;
            }
            // Near a discontinuity: explicit sums on this surface only, over a
            // small window, or the full one where its normal is too uncertain
            // (with r <= EDGE_RADIUS_PX the small window is the full one).
            let small = r.min(EDGE_RADIUS_PX);
            let window = (
                u.saturating_sub(small),
                v.saturating_sub(small),
                (u + small + 1).min(w),
                (v + small + 1).min(h),
            );
            let full = (small < r).then_some((u0, v0, u1, v1));
            near.pixels.push((u, p, full));
            near.small.push(OnSurface { window, at: p });
        }
        near.moments.resize(near.small.len(), [0.0; 10]);
        columns.moments_on_surfaces(w, ratio, &near.small, &mut near.moments);
        let mut doubtful = Doubtful::default();
        for (&(u, p, full), &m) in near.pixels.iter().zip(&near.moments) {
            match full {
                Some(full) => {
                    let out = (&mut batch, &mut *normals, &mut *curvature);
                    doubtful.push((u, p), full, m, &sums, out);
                }
                None => batch.push(u, p, m, normals, curvature),
            }
        }
        doubtful.decide(&sums, (&mut batch, &mut *normals, &mut *curvature));
        batch.flush(normals, curvature);
    };
    // Bands of rows, each walking its own table rows down from the top (the
    // same sums in the same order, so any banding gives the same cloud).
    let band = |first: usize, normals: &mut [Vector3<f32>], curvature: &mut [f32]| {
        let mut moments = MomentRows::new(&columns, w, 2 * r_max + 2);
        let mut near = NearEdges::default();
        let rows = normals.chunks_mut(w).zip(curvature.chunks_mut(w));
        for (k, (n, c)) in rows.enumerate() {
            row(first + k, (&mut moments, &mut near), n, c);
        }
    };
    let mut normals = vec![Vector3::repeat(f32::NAN); w * h];
    let mut curvature = vec![f32::NAN; w * h];
    if parallel {
        use rayon::prelude::*;
        let rows_per_band = h.div_ceil(4 * rayon::current_num_threads()).max(1);
        normals
            .par_chunks_mut(rows_per_band * w)
            .zip(curvature.par_chunks_mut(rows_per_band * w))
            .enumerate()
            .for_each(|(b, (n, c))| band(b * rows_per_band, n, c));
    } else {
        band(0, &mut normals, &mut curvature);
    }
    // The columns the sums read are the cloud's points, once their padding goes.
    let xyz = [columns.x, columns.y, columns.z].map(|mut c| {
        c.truncate(w * h);
        c
    });
    Cloud::new((w, h), *k, xyz, normals, curvature)
}

/// The pixel half-size of a point's normal window at each depth z:
/// round(c / z) clamped to [r_min, r_max], with c = normal_radius fx
/// ([`Radii::exact`]), read off the depths where it steps down instead of
/// dividing at every pixel (the division stalled the row scan).
struct Radii {
    r_min: usize,
    /// For each r in (r_min, r_max], the farthest depth whose radius is at least r.
    farthest: Vec<f32>,
}

impl Radii {
    fn new(c: f64, r_min: usize, r_max: usize) -> Radii {
        // The radius never grows with depth (each step of `exact` is
        // monotone), so the depths of radius >= r are (0, farthest]: the
        // last positive f32 where it holds, by bisection on the bit
        // patterns (positive floats sort as their bits do).
        let farthest = (r_min + 1..=r_max)
            .map(|r| {
                let holds = |bits: u32| Radii::exact(c, r_min, r_max, f32::from_bits(bits)) >= r;
                let (mut lo, mut hi) = (1u32, f32::MAX.to_bits());
                if !holds(lo) {
                    return 0.0;
                }
                if holds(hi) {
                    return f32::MAX;
                }
                // Throughout: holds(lo) and not holds(hi).
                while hi - lo > 1 {
                    let mid = lo + (hi - lo) / 2;
                    if holds(mid) { lo = mid } else { hi = mid }
                }
                f32::from_bits(lo)
            })
            .collect();
        Radii { r_min, farthest }
    }

    /// The radius by its definition: rounded by + 0.5 and truncation (the
    /// value is positive; round() is a libm call).
    fn exact(c: f64, r_min: usize, r_max: usize, z: f32) -> usize {
        ((c / z as f64 + 0.5) as usize).clamp(r_min, r_max)
    }

    /// The radius at depth `z` (finite, positive).
    #[inline]
    fn at(&self, z: f32) -> usize {
        self.r_min
            + self
                .farthest
                .iter()
                .map(|&f| usize::from(z <= f))
                .sum::<usize>()
    }
}

/// The points as three coordinate arrays (NaN where there is no reading),
/// padded by one lane group so that a window's last group may overrun its row.
struct Columns {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
}

/// Lanes summed side by side in [`Columns::moments_on_surface`].
const LANES: usize = 4;

impl Columns {
    /// The frame's readings back-projected, `Intrinsics::back_project`'s
    /// arithmetic four pixels of a row at a time; NaN where there is no
    /// reading (a depth not finite and positive) or the point is outside `roi`.
    fn back_projected(frame: &Frame, roi: Option<&Roi>) -> Columns {
        let (w, h) = (frame.width() as usize, frame.height() as usize);
        let k = &frame.intrinsics;
        let none = vec![f32::NAN; w * h + LANES];
        let mut columns = Columns {
            x: none.clone(),
            y: none.clone(),
            z: none,
        };
        let [cx, cy, fx, fy] = [k.cx, k.cy, k.fx, k.fy].map(f64x4::splat);
        let lane = f64x4::from([0.0, 1.0, 2.0, 3.0]);
        for v in 0..h {
            let dy = f64x4::splat(v as f64) - cy;
            for u0 in (0..w).step_by(LANES) {
                let (i0, n) = (v * w + u0, (w - u0).min(LANES));
                let depth: [f32; LANES] =
                    std::array::from_fn(|l| if l < n { frame.depth[i0 + l] } else { 0.0 });
                let z = f64x4::from(depth.map(f64::from));
                let x = ((f64x4::splat(u0 as f64) + lane - cx) * z / fx).to_array();
                let y = (dy * z / fy).to_array();
                for l in 0..n {
                    let z = depth[l];
                    let valid = z.is_finite()
                        && z > 0.0
                        && roi.is_none_or(|roi| roi.contains([x[l], y[l], z as f64]));
                    if valid {
                        columns.x[i0 + l] = x[l] as f32;
                        columns.y[i0 + l] = y[l] as f32;
                        columns.z[i0 + l] = z;
                    }
                }
            }
        }
        columns
    }

    fn point(&self, i: usize) -> Vector3<f32> {
        Vector3::new(self.x[i], self.y[i], self.z[i])
    }

    /// The moments of each request (see [`Columns::moments_on_surface`]),
    /// two requests with windows of one shape at a time.
    fn moments_on_surfaces(
        &self,
        w: usize,
        ratio: f32,
        requests: &[OnSurface],
        out: &mut [[f64; 10]],
    ) {
        let shape = |r: &OnSurface| (r.window.2 - r.window.0, r.window.3 - r.window.1);
        let mut spare = [0.0; 10];
        let mut k = 0;
        while k < requests.len() {
            let a = requests[k];
            match requests.get(k + 1).filter(|b| shape(b) == shape(&a)) {
                Some(&b) => {
                    let (first, second) = out[k..].split_at_mut(1);
                    self.moments_on_surface(w, ratio, [a, b], [&mut first[0], &mut second[0]]);
                    k += 2;
                }
                None => {
                    self.moments_on_surface(w, ratio, [a, a], [&mut out[k], &mut spare]);
                    k += 1;
                }
            }
        }
    }

    /// Moments, relative to `at`, of the points of a window's pixels on
    /// `at`'s surface, for two windows of one shape side by side (lanes 0-3
    /// the first, 4-7 the second: each lane's arithmetic is what four lanes of
    /// one window would do). The sums are f32 over offsets of a few
    /// centimetres (their rounding is far below a sensor's noise), in lanes;
    /// relative moments give the same scatter as absolute ones.
    fn moments_on_surface<'a>(
        &'a self,
        w: usize,
        ratio: f32,
        [a, b]: [OnSurface; 2],
        [out_a, out_b]: [&mut [f64; 10]; 2],
    ) {
        let (width, rows) = (a.window.2 - a.window.0, a.window.3 - a.window.1);
        debug_assert_eq!(
            (width, rows),
            (b.window.2 - b.window.0, b.window.3 - b.window.1)
        );
        let halves = |fa: f32, fb: f32| f32x8::from([fa, fa, fa, fa, fb, fb, fb, fb]);
        let (ax, ay, az) = (
            halves(a.at.x, b.at.x),
            halves(a.at.y, b.at.y),
            halves(a.at.z, b.at.z),
        );
        let ratio = f32x8::splat(ratio);
        let pair = |a: &[f32], b: &[f32]| -> f32x8 {
            let mut group = [0.0f32; 2 * LANES];
            group[..LANES].copy_from_slice(a);
            group[LANES..].copy_from_slice(b);
            f32x8::from(group)
        };
        // The count is whole numbers, kept as integers off the vector adds
        // (each lane's f32 count was exact; so is their sum); acc[k]: moment k + 1.
        let mut counts = [0u32; 2];
        let mut acc = [f32x8::ZERO; 9];
        // Every lane group of a row is whole but the last, which the row's end cuts.
        let lane = f32x8::from([0.0, 1.0, 2.0, 3.0, 0.0, 1.0, 2.0, 3.0]);
        let tail = lane.simd_lt(f32x8::splat(((width - 1) % LANES + 1) as f32));
        let groups = (width - 1) / LANES + 1;
        let span = groups * LANES;
        for k in 0..rows {
            let (ra, rb) = (
                (a.window.1 + k) * w + a.window.0,
                (b.window.1 + k) * w + b.window.0,
            );
            let row = |c: &'a [f32], r: usize| c[r..r + span].chunks_exact(LANES);
            let (xa, ya, za) = (row(&self.x, ra), row(&self.y, ra), row(&self.z, ra));
            let (xb, yb, zb) = (row(&self.x, rb), row(&self.y, rb), row(&self.z, rb));
            let groups_of_row = xa.zip(ya).zip(za).zip(xb.zip(yb).zip(zb)).enumerate();
            for (g, (((xa, ya), za), ((xb, yb), zb))) in groups_of_row {
                let z = pair(za, zb);
                // z < az ? z : az in one instruction (az is never NaN).
                let nearer = z.fast_min(az);
                // `same_surface` in lanes; false for NaN: a hole is on no surface.
                let mut on = (z - az).abs().simd_le(ratio * nearer);
                if g + 1 == groups {
                    on &= tail;
                }
                let x = (pair(xa, xb) - ax) & on;
                let y = (pair(ya, yb) - ay) & on;
                let dz = (z - az) & on;
                let bits = on.to_bitmask();
                counts[0] += (bits & ((1 << LANES) - 1)).count_ones();
                counts[1] += (bits >> LANES).count_ones();
                acc[0] += x;
                acc[1] += y;
                acc[2] += dz;
                acc[3] += x * x;
                acc[4] += x * y;
                acc[5] += x * dz;
                acc[6] += y * y;
                acc[7] += y * dz;
                acc[8] += dz * dz;
            }
        }
        // Each window's moments: its four lanes summed in f64 in lane order.
        let lanes = acc.map(|a| a.to_array());
        for (half, out) in [out_a, out_b].into_iter().enumerate() {
            let first = half * LANES;
            out[0] = counts[half] as f64;
            for (sum, moment) in out[1..].iter_mut().zip(&lanes) {
                *sum = moment[first] as f64;
            }
            for l in first + 1..first + LANES {
                for (sum, moment) in out[1..].iter_mut().zip(&lanes) {
                    *sum += moment[l] as f64;
                }
            }
        }
    }
}

/// Pixel half-size of the small explicit neighbourhood tried first next to a depth discontinuity.
const EDGE_RADIUS_PX: usize = 3;

/// Summed-area table of the readings that break from the next reading along
/// their row or column (holes skipped, so a step seen across a shadow breaks
/// too): a window holds one surface when it holds no break.
struct Breaks {
    stride: usize,
    sums: Vec<u32>,
}

impl Breaks {
    /// The breaks between these depths (row-major, `w` a row; NaN: no reading;
    /// anything past w h is ignored).
    fn new(depth: &[f32], w: usize, h: usize, ratio: f32) -> Breaks {
        let mut breaks = vec![false; w * h];
        // The last reading seen in each column, as rows go by.
        let mut above: Vec<Option<usize>> = vec![None; w];
        for v in 0..h {
            let mut left: Option<usize> = None;
            for (u, last_above) in above.iter_mut().enumerate() {
                let i = v * w + u;
                let z = depth[i];
                if !z.is_finite() {
                    continue;
                }
                for j in [left, *last_above].into_iter().flatten() {
                    if !same_surface(depth[j], z, ratio) {
                        breaks[i] = true;
                        breaks[j] = true;
                    }
                }
                left = Some(i);
                *last_above = Some(i);
            }
        }
        let stride = w + 1;
        let mut sums = vec![0u32; stride * (h + 1)];
        for v in 0..h {
            let mut row = 0u32;
            for u in 0..w {
                row += u32::from(breaks[v * w + u]);
                sums[(v + 1) * stride + u + 1] = sums[v * stride + u + 1] + row;
            }
        }
        Breaks { stride, sums }
    }

    /// Whether pixels [u0, u1) x [v0, v1) hold no break.
    fn none_in(&self, u0: usize, v0: usize, u1: usize, v1: usize) -> bool {
        let s = self.stride;
        self.sums[v1 * s + u1] + self.sums[v0 * s + u0]
            == self.sums[v0 * s + u1] + self.sums[v1 * s + u0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The radii read off their step depths are the defined ones: at every
    /// step depth and the floats either side of it, and across the range.
    #[test]
    fn radii_step_where_the_division_does() {
        for (c, r_min, r_max) in [
            (6.13, 2, 8),
            (0.01 * 525.0, 2, 20),
            (3.0, 2, 2),
            (40.0, 2, 5),
        ] {
            let radii = Radii::new(c, r_min, r_max);
            let check = |z: f32| {
                assert_eq!(radii.at(z), Radii::exact(c, r_min, r_max, z), "c {c} z {z}");
            };
            for &f in radii
                .farthest
                .iter()
                .filter(|f| **f > 0.0 && **f < f32::MAX)
            {
                check(f);
                check(f32::from_bits(f.to_bits() + 1));
                check(f32::from_bits(f.to_bits() - 1));
            }
            let mut z = 1e-4f32;
            while z < 100.0 {
                check(z);
                z *= 1.0007;
            }
        }
    }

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
    fn four_lanes_judge_a_normal_uncertain_as_the_scalar_error_does() {
        // Moments of seeded patches: noisy planes, thin lines, a few points,
        // none; the thresholds include each patch's own error.
        let mut draw = crate::geometry::centred_draws(3);
        let mut patches = Vec::new();
        for k in 0..2000 {
            let count = [0, 3, 5, 6, 7, 12, 49, 200][k % 8];
            let (noise, thin) = (0.01 * draw().abs(), if k % 5 == 0 { 1e-4 } else { 1.0 });
            let mut m = [0.0f64; 10];
            for _ in 0..count {
                let (x, y) = (0.02 * draw(), 0.02 * thin * draw());
                let z = 0.3 * x - 0.2 * y + noise * draw();
                let terms = [1.0, x, y, z, x * x, x * y, x * z, y * y, y * z, z * z];
                for (sum, t) in m.iter_mut().zip(terms) {
                    *sum += t;
                }
            }
            patches.push(m);
        }
        let mut verdicts = [0usize; 2];
        for group in patches.chunks(4) {
            let lanes: [[f64; 10]; 4] = std::array::from_fn(|l| group[l % group.len()]);
            for max in [
                1f64.to_radians(),
                normal_error(&lanes[0]),
                0.0,
                f64::INFINITY,
            ] {
                let over = too_uncertain(&lanes, max);
                for (l, m) in lanes.iter().enumerate() {
                    assert_eq!(over[l], normal_error(m) > max, "{m:?} at {max}");
                    verdicts[usize::from(over[l])] += 1;
                }
            }
        }
        assert!(verdicts[0] > 1000 && verdicts[1] > 1000, "{verdicts:?}");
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

    /// The lane sums count exactly the window's readings on the centre's
    /// surface (holes, the other side of a step and the lanes past a
    /// window's last column left out), and their other moments are a plain
    /// loop's within f32 rounding: windows 1 to 17 pixels wide, two at a time.
    #[test]
    fn lane_sums_on_a_surface_are_a_plain_loops() {
        let f = frame(|u, v| match (u % 13, v % 11) {
            (0, _) => f32::NAN,
            (1..5, 2..6) => 0.45 + 0.001 * (u % 7) as f32,
            _ => 0.6 + 0.002 * v as f32 - 0.001 * u as f32,
        });
        let columns = Columns::back_projected(&f, None);
        let (w, ratio) = (160, DetectorConfig::default().discontinuity_ratio);
        let plain = |r: &OnSurface| {
            let (u0, v0, u1, v1) = r.window;
            let mut m = [0.0f64; 10];
            for i in (v0..v1).flat_map(|v| (u0..u1).map(move |u| v * w + u)) {
                let q = columns.point(i);
                if !same_surface(q.z, r.at.z, ratio) {
                    continue;
                }
                let d = (q - r.at).cast::<f64>();
                let terms = [1.0, d.x, d.y, d.z, d.x * d.x, d.x * d.y];
                let more = [d.x * d.z, d.y * d.y, d.y * d.z, d.z * d.z];
                for (s, t) in m.iter_mut().zip(terms.iter().chain(&more)) {
                    *s += t;
                }
            }
            m
        };
        let mut counted = 0.0;
        for width in 1..=17 {
            let requests: Vec<OnSurface> = [(3, 2), (20, 4), (41, 30), (100, 50), (7, 9)]
                .iter()
                .map(|&(u0, v0)| OnSurface {
                    window: (u0, v0, u0 + width, v0 + 9),
                    at: columns.point((v0 + 4) * w + u0 + width / 2),
                })
                .filter(|r| r.at.z.is_finite())
                .collect();
            let mut out = vec![[0.0; 10]; requests.len()];
            columns.moments_on_surfaces(w, ratio, &requests, &mut out);
            for (r, m) in requests.iter().zip(&out) {
                let want = plain(r);
                assert_eq!(m[0], want[0], "count, width {width}, {:?}", r.window);
                for k in 1..10 {
                    assert!((m[k] - want[k]).abs() < 1e-6, "moment {k}, width {width}");
                }
                counted += m[0];
            }
        }
        // The windows hold both surfaces and holes, so the count means something.
        assert!(counted > 1000.0, "{counted}");
    }

    #[test]
    fn bands_of_rows_on_three_threads_give_the_cloud_of_one() {
        // Steps and a tilted plane, so both the table and the explicit sums run.
        let f = frame(|u, v| match (u / 40, v / 30) {
            (1, 1) | (2, 2) => 0.45,
            (3, _) => f32::NAN,
            _ => 0.6 / (1.0 - 0.3 * (u as f32 - 80.0) / 150.0),
        });
        let config = DetectorConfig::default();
        let one = build_cloud(&f, &config);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let three = pool.install(|| build_cloud_on(&f, &config, true));
        let bits = |c: &Cloud| -> Vec<u32> {
            c.normals
                .iter()
                .flat_map(|n| n.iter().map(|x| x.to_bits()))
                .chain(c.curvature.iter().map(|x| x.to_bits()))
                .collect()
        };
        assert_eq!(bits(&one), bits(&three));
        assert!(one.normals.iter().filter(|n| n.x.is_finite()).count() > 12000);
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
