//! The edges stage 2 uses (paper, "Finding two boundary lines", E_c and
//! E_d): colour edges by Canny on (r+g+b)/3, as PCL's RGB Canny, and depth edges as PCL's
//! organized edge detection names them: occluding, occluded, NaN boundary,
//! high curvature.

use super::cloud::{Cloud, same_surface};
use super::config::DetectorConfig;
use crate::sensor::Frame;

/// Depth edge kinds, as bit flags per pixel.
pub mod depth_edge {
    /// The nearer side of a depth jump.
    pub const OCCLUDING: u8 = 1;
    /// The farther side of a depth jump.
    pub const OCCLUDED: u8 = 2;
    /// A reading next to a pixel with none.
    pub const NAN_BOUNDARY: u8 = 4;
    /// A crease: curvature above the threshold.
    pub const HIGH_CURVATURE: u8 = 8;
}

/// The edge maps of a frame.
#[derive(Clone, Debug)]
pub struct Edges {
    /// E_c: Canny edges of the colour image.
    pub color: Vec<bool>,
    /// E_d: depth edge flags (see [`depth_edge`]), 0 = none.
    pub depth: Vec<u8>,
}

pub fn detect_edges(frame: &Frame, cloud: &Cloud, config: &DetectorConfig) -> Edges {
    let (w, h) = (cloud.width, cloud.height);
    let grey: Vec<f32> = frame
        .color
        .chunks_exact(3)
        .map(|p| (p[0] as f32 + p[1] as f32 + p[2] as f32) / 3.0)
        .collect();
    let color = canny(
        &grey,
        w,
        h,
        config.canny_sigma,
        config.canny_low,
        config.canny_high,
    );
    Edges {
        color,
        depth: depth_edges(cloud, config),
    }
}

/// Depth edges between 4-neighbours.
pub fn depth_edges(cloud: &Cloud, config: &DetectorConfig) -> Vec<u8> {
    let (w, h) = (cloud.width, cloud.height);
    let (ratio, creased) = (config.depth_edge_ratio, config.curvature_edge_threshold);
    let zs = &cloud.depth;
    let mut flags = vec![0u8; w * h];
    // Rows with both rows beside them: the interior pixels branch-free, in
    // lanes; the rest (the border) pixel by pixel.
    for v in 0..h {
        let at = v * w;
        let row = &mut flags[at..at + w];
        if v == 0 || v + 1 == h || w < 3 {
            for (u, f) in row.iter_mut().enumerate() {
                *f = depth_edges_at(cloud, u, v, config);
            }
            continue;
        }
        let (up, mid, down) = (&zs[at - w..at], &zs[at..at + w], &zs[at + w..at + 2 * w]);
        let curvature = &cloud.curvature[at + 1..at + w - 1];
        let inner = mid
            .windows(3)
            .zip(&up[1..w - 1])
            .zip(&down[1..w - 1])
            .zip(curvature);
        for (f, (((near, &above), &below), &c)) in row[1..w - 1].iter_mut().zip(inner) {
            let z = near[1];
            let sides = edge_to(z, near[0], ratio)
                | edge_to(z, near[2], ratio)
                | edge_to(z, above, ratio)
                | edge_to(z, below, ratio);
            let flag = sides | (depth_edge::HIGH_CURVATURE * u8::from(c > creased));
            *f = flag * u8::from(z.is_finite());
        }
        row[0] = depth_edges_at(cloud, 0, v, config);
        row[w - 1] = depth_edges_at(cloud, w - 1, v, config);
    }
    flags
}

/// The depth edge flags of pixel (u, v) (0 where it has no reading): its
/// 4-neighbours inside the image, and its curvature.
fn depth_edges_at(cloud: &Cloud, u: usize, v: usize, config: &DetectorConfig) -> u8 {
    let (w, i) = (cloud.width, v * cloud.width + u);
    let z = cloud.depth[i];
    if !z.is_finite() {
        return 0;
    }
    let mut f = 0u8;
    for j in crate::geometry::neighbours4(i, w, cloud.height) {
        f |= edge_to(z, cloud.depth[j], config.depth_edge_ratio);
    }
    if cloud.curvature[i] > config.curvature_edge_threshold {
        f |= depth_edge::HIGH_CURVATURE;
    }
    f
}

/// What a reading at depth z is to a 4-neighbour at zj: nothing on the same
/// surface, the nearer (occluding) or farther (occluded) side of a jump, or
/// beside a hole (zj NaN); without branches, so that rows go through in lanes.
#[inline(always)]
fn edge_to(z: f32, zj: f32, ratio: f32) -> u8 {
    let hole = !zj.is_finite();
    let apart = !hole & !same_surface(z, zj, ratio);
    let side = if z < zj {
        depth_edge::OCCLUDING
    } else {
        depth_edge::OCCLUDED
    };
    (depth_edge::NAN_BOUNDARY * u8::from(hole)) | (side * u8::from(apart))
}

/// Canny edge detector: Gaussian blur, Sobel gradient, non-maximum
/// suppression along the gradient, hysteresis between `low` and `high`.
pub fn canny(grey: &[f32], w: usize, h: usize, sigma: f32, low: f32, high: f32) -> Vec<bool> {
    let blurred = gaussian_blur(grey, w, h, sigma);
    let mut mag = vec![0.0f32; w * h];
    let mut dir = vec![0u8; w * h];
    for v in 1..h.saturating_sub(1) {
        for u in 1..w - 1 {
            let p = |du: isize, dv: isize| {
                blurred[(v as isize + dv) as usize * w + (u as isize + du) as usize]
            };
            let gx = p(1, -1) + 2.0 * p(1, 0) + p(1, 1) - p(-1, -1) - 2.0 * p(-1, 0) - p(-1, 1);
            let gy = p(-1, 1) + 2.0 * p(0, 1) + p(1, 1) - p(-1, -1) - 2.0 * p(0, -1) - p(1, -1);
            let i = v * w + u;
            mag[i] = gradient_magnitude(gx, gy);
            if mag[i] < low {
                continue; // no edge: its direction is never read
            }
            dir[i] = gradient_sector(gx, gy);
        }
    }
    let mut strong = vec![0u8; w * h]; // 0 none, 1 weak, 2 strong
    for v in 1..h.saturating_sub(1) {
        for u in 1..w - 1 {
            let i = v * w + u;
            let m = mag[i];
            if m < low {
                continue;
            }
            let (a, b) = match dir[i] {
                0 => (i - 1, i + 1),
                1 => (i - w - 1, i + w + 1),
                2 => (i - w, i + w),
                _ => (i - w + 1, i + w - 1),
            };
            if m >= mag[a] && m > mag[b] {
                strong[i] = if m >= high { 2 } else { 1 };
            }
        }
    }
    let mut edges = vec![false; w * h];
    let mut stack: Vec<usize> = (0..w * h).filter(|&i| strong[i] == 2).collect();
    for &i in &stack {
        edges[i] = true;
    }
    while let Some(i) = stack.pop() {
        let (u, v) = (i % w, i / w);
        for dv in -1isize..=1 {
            for du in -1isize..=1 {
                let (nu, nv) = (u as isize + du, v as isize + dv);
                if nu < 0 || nv < 0 || nu >= w as isize || nv >= h as isize {
                    continue;
                }
                let j = nv as usize * w + nu as usize;
                if !edges[j] && strong[j] == 1 {
                    edges[j] = true;
                    stack.push(j);
                }
            }
        }
    }
    edges
}

/// sqrt(gx^2 + gy^2) of finite components, summed in f64 (where the squares
/// of f32s are exact) and rounded once to f32: how glibc's `hypotf` computes
/// it, inlined where its call cost as much as the rest of the gradient.
fn gradient_magnitude(gx: f32, gy: f32) -> f32 {
    let (x, y) = (gx as f64, gy as f64);
    (x * x + y * y).sqrt() as f32
}

/// The gradient's direction quantised to 0, 45, 90 or 135 degrees (0..4,
/// the nearest; y down the image), by comparing |gy| with tan(22.5) |gx| and
/// tan(67.5) |gx| instead of taking its angle.
fn gradient_sector(gx: f32, gy: f32) -> u8 {
    const TAN_22_5: f32 = std::f32::consts::SQRT_2 - 1.0;
    const TAN_67_5: f32 = std::f32::consts::SQRT_2 + 1.0;
    let (ax, ay) = (gx.abs(), gy.abs());
    if ay < TAN_22_5 * ax || ay == 0.0 {
        0
    } else if ay >= TAN_67_5 * ax {
        2
    } else if (gx > 0.0) == (gy > 0.0) {
        1
    } else {
        3
    }
}

fn gaussian_blur(img: &[f32], w: usize, h: usize, sigma: f32) -> Vec<f32> {
    let radius = (3.0 * sigma).ceil().max(1.0) as isize;
    let kernel: Vec<f32> = (-radius..=radius)
        .map(|x| (-(x * x) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let total: f32 = kernel.iter().sum();
    let kernel: Vec<f32> = kernel.iter().map(|k| k / total).collect();
    let rows = convolve(img, w, h, &kernel, true);
    convolve(&rows, w, h, &kernel, false)
}

/// One pass of a separable filter with an odd `kernel`, along rows
/// (`horizontal`) or columns; the border pixels repeat outwards. Each output
/// is the kernel's products summed in kernel order; away from the border a
/// whole row of outputs accumulates one tap at a time (the same sums, in
/// loops the compiler vectorises).
fn convolve(img: &[f32], w: usize, h: usize, kernel: &[f32], horizontal: bool) -> Vec<f32> {
    let r = kernel.len() / 2;
    let clamp = |x: isize, n: usize| x.clamp(0, n as isize - 1) as usize;
    // One output by the definition, at any pixel.
    let at = |u: usize, v: usize| -> f32 {
        let mut taps = kernel.iter().enumerate().map(|(k, c)| {
            let d = k as isize - r as isize;
            let j = if horizontal {
                v * w + clamp(u as isize + d, w)
            } else {
                clamp(v as isize + d, h) * w + u
            };
            c * img[j]
        });
        let first = taps.next().unwrap_or(0.0);
        taps.fold(first, |sum, x| sum + x)
    };
    let mut out = vec![0.0f32; w * h];
    for (v, row) in out.chunks_exact_mut(w).enumerate() {
        if horizontal && w > 2 * r {
            let src = &img[v * w..(v + 1) * w];
            let inner = &mut row[r..w - r];
            for (o, &x) in inner.iter_mut().zip(&src[..w - 2 * r]) {
                *o = kernel[0] * x;
            }
            for (k, &c) in kernel.iter().enumerate().skip(1) {
                for (o, &x) in inner.iter_mut().zip(&src[k..k + w - 2 * r]) {
                    *o += c * x;
                }
            }
            for u in (0..r).chain(w - r..w) {
                row[u] = at(u, v);
            }
        } else if !horizontal && v >= r && v + r < h {
            let src = |k: usize| &img[(v + k - r) * w..(v + k - r + 1) * w];
            for (o, &x) in row.iter_mut().zip(src(0)) {
                *o = kernel[0] * x;
            }
            for (k, &c) in kernel.iter().enumerate().skip(1) {
                for (o, &x) in row.iter_mut().zip(src(k)) {
                    *o += c * x;
                }
            }
        } else {
            for (u, o) in row.iter_mut().enumerate() {
                *o = at(u, v);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_blur_sums_each_pixel_as_the_definition_does() {
        // Border and interior, and images narrower and shorter than the kernel.
        for (w, h) in [(37, 23), (5, 4), (1, 9)] {
            let img: Vec<f32> = (0..w * h)
                .map(|i| ((i * 7919 % 255) as f32 * 0.37).sin() * 100.0 + 120.0)
                .collect();
            let kernel = [0.05f32, 0.1, 0.2, 0.3, 0.2, 0.1, 0.05];
            for horizontal in [true, false] {
                let out = convolve(&img, w, h, &kernel, horizontal);
                for v in 0..h {
                    for u in 0..w {
                        let mut sum = 0.0f32;
                        for (k, c) in kernel.iter().enumerate() {
                            let d = k as isize - 3;
                            let (x, y) = if horizontal {
                                ((u as isize + d).clamp(0, w as isize - 1) as usize, v)
                            } else {
                                (u, (v as isize + d).clamp(0, h as isize - 1) as usize)
                            };
                            sum += c * img[y * w + x];
                        }
                        assert_eq!(out[v * w + u].to_bits(), sum.to_bits(), "({u}, {v})");
                    }
                }
            }
        }
    }

    #[test]
    fn the_gradient_magnitude_equals_the_library_hypot() {
        // Gradients of images of 0-255 (Sobel: up to 4 x 255 a component),
        // and small ones; bit for bit, so no edge moves.
        use crate::geometry::uniform;
        use rand_chacha::{ChaCha8Rng, rand_core::SeedableRng};
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        for k in 0..200_000 {
            let scale = [1e-3, 1.0, 255.0, 1020.0][k % 4];
            let mut draw = || (scale * (2.0 * uniform(&mut rng) - 1.0)) as f32;
            let (gx, gy) = (draw(), draw());
            let m = gradient_magnitude(gx, gy);
            assert_eq!(m.to_bits(), gx.hypot(gy).to_bits(), "({gx}, {gy})");
        }
        assert_eq!(gradient_magnitude(3.0, -4.0), 5.0);
        assert_eq!(gradient_magnitude(0.0, 0.0), 0.0);
    }

    #[test]
    fn the_gradient_sector_is_the_nearest_of_four_directions() {
        // Every direction in 1-degree steps, off the sector boundaries.
        for tenth in (0..3600).filter(|t| (t - 225) % 450 != 0) {
            let angle = (tenth as f32 / 10.0).to_radians();
            let (gx, gy) = (100.0 * angle.cos(), 100.0 * angle.sin());
            let nearest = ((tenth as f32 / 10.0 + 22.5) / 45.0) as u8 % 4;
            assert_eq!(
                gradient_sector(gx, gy),
                nearest,
                "{} deg",
                tenth as f32 / 10.0
            );
        }
    }

    /// The row-wise flags are the definition's at every pixel: PCL's
    /// organized-edge kinds between 4-neighbours inside the image, none at a
    /// pixel with no reading.
    #[test]
    fn depth_edges_are_the_definitions_at_every_pixel() {
        use crate::sensor::Intrinsics;
        let k = Intrinsics {
            fx: 100.0,
            fy: 100.0,
            cx: 20.0,
            cy: 15.0,
            width: 41,
            height: 29,
        };
        // Two plateaus, a slope, holes, and steps just either side of the ratio.
        let mut cloud = Cloud::of_depths(k, |u, v| match (u * 7 + v * 13) % 17 {
            0 => f64::NAN,
            1 => 0.6 * 1.019,
            2 => 0.6 * 1.021,
            _ if u > 25 => 0.4,
            _ => 0.6 + 0.001 * v as f64,
        });
        for (i, c) in cloud.curvature.iter_mut().enumerate() {
            *c = [0.01, 0.2, f32::NAN][i % 3];
        }
        let config = DetectorConfig::default();
        let flags = depth_edges(&cloud, &config);
        let (w, h) = (41, 29);
        let mut kinds = [0usize; 4];
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                let z = cloud.depth[i];
                let mut expected = 0u8;
                if z.is_finite() {
                    for j in crate::geometry::neighbours4(i, w, h) {
                        let zj = cloud.depth[j];
                        expected |= if !zj.is_finite() {
                            depth_edge::NAN_BOUNDARY
                        } else if same_surface(z, zj, config.depth_edge_ratio) {
                            0
                        } else if z < zj {
                            depth_edge::OCCLUDING
                        } else {
                            depth_edge::OCCLUDED
                        };
                    }
                    if cloud.curvature[i] > config.curvature_edge_threshold {
                        expected |= depth_edge::HIGH_CURVATURE;
                    }
                }
                assert_eq!(flags[i], expected, "({u}, {v})");
                for (b, n) in kinds.iter_mut().enumerate() {
                    *n += usize::from(expected & (1 << b) != 0);
                }
            }
        }
        assert!(
            kinds.iter().all(|&n| n > 20),
            "every kind occurs: {kinds:?}"
        );
    }

    #[test]
    fn canny_finds_a_step_and_nothing_in_flat_areas() {
        let (w, h) = (40, 30);
        let grey: Vec<f32> = (0..w * h)
            .map(|i| if i % w < 20 { 50.0 } else { 200.0 })
            .collect();
        let e = canny(&grey, w, h, 1.0, 40.0, 100.0);
        for v in 3..h - 3 {
            let cols: Vec<usize> = (0..w).filter(|&u| e[v * w + u]).collect();
            assert!(
                !cols.is_empty() && cols.iter().all(|&u| u == 19 || u == 20),
                "row {v}: {cols:?}"
            );
        }
    }
}
