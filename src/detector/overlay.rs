//! Pictures of a detection, as in the paper's figures: `overlay.png` (segments
//! tinted, the boundary lines of every valid handle, the top five handles
//! with their closing axis and rank) and the Fig. 4 debug panels.

use super::Detection;
use super::segments::UNSEGMENTED;
use crate::sensor::Frame;
use crate::sensor::frame::encode_rgb_png;
use nalgebra::Vector3;

/// An RGB8 image to draw on.
pub struct Canvas {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

/// A distinct, stable colour per id.
pub fn palette(id: u32) -> [u8; 3] {
    let h = id.wrapping_mul(2654435761);
    [
        (h >> 24) as u8 | 0x40,
        (h >> 16) as u8 | 0x40,
        (h >> 8) as u8 | 0x40,
    ]
}

const DIGITS: [[u8; 5]; 10] = [
    [7, 5, 5, 5, 7],
    [2, 6, 2, 2, 7],
    [7, 1, 7, 4, 7],
    [7, 1, 7, 1, 7],
    [5, 5, 7, 1, 1],
    [7, 4, 7, 1, 7],
    [7, 4, 7, 5, 7],
    [7, 1, 1, 1, 1],
    [7, 5, 7, 5, 7],
    [7, 5, 7, 1, 7],
];

impl Canvas {
    pub fn new(width: usize, height: usize, fill: [u8; 3]) -> Canvas {
        Canvas {
            width,
            height,
            rgb: fill.repeat(width * height),
        }
    }

    pub fn from_frame(frame: &Frame) -> Canvas {
        Canvas {
            width: frame.width() as usize,
            height: frame.height() as usize,
            rgb: frame.color.clone(),
        }
    }

    pub fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = 3 * (y as usize * self.width + x as usize);
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    pub fn blend(&mut self, i: usize, c: [u8; 3], alpha: f32) {
        for (v, &target) in self.rgb[3 * i..3 * i + 3].iter_mut().zip(&c) {
            *v = (*v as f32 * (1.0 - alpha) + target as f32 * alpha) as u8;
        }
    }

    /// A line of the given thickness (px).
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], c: [u8; 3], thickness: i64) {
        let steps = ((b[0] - a[0]).abs().max((b[1] - a[1]).abs()).ceil() as usize).max(1);
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            let (x, y) = (
                (a[0] + t * (b[0] - a[0])).round() as i64,
                (a[1] + t * (b[1] - a[1])).round() as i64,
            );
            for dy in -(thickness / 2)..=(thickness - 1) / 2 {
                for dx in -(thickness / 2)..=(thickness - 1) / 2 {
                    self.put(x + dx, y + dy, c);
                }
            }
        }
    }

    /// A number in a 3x5 pixel font, scaled, with a dark outline.
    pub fn number(&mut self, x: i64, y: i64, n: usize, c: [u8; 3], scale: i64) {
        for (k, ch) in n.to_string().bytes().enumerate() {
            let glyph = DIGITS[(ch - b'0') as usize];
            let x0 = x + k as i64 * 4 * scale;
            for pass in 0..2 {
                for (row, bits) in glyph.iter().enumerate() {
                    for col in 0..3 {
                        if bits >> (2 - col) & 1 == 1 {
                            for dy in 0..scale {
                                for dx in 0..scale {
                                    let (px, py) =
                                        (x0 + col * scale + dx, y + row as i64 * scale + dy);
                                    if pass == 0 {
                                        for (ox, oy) in [(-1, 0), (1, 0), (0, -1), (0, 1)] {
                                            self.put(px + ox, py + oy, [0, 0, 0]);
                                        }
                                    } else {
                                        self.put(px, py, c);
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    pub fn png(&self) -> crate::Result<Vec<u8>> {
        encode_rgb_png(&self.rgb, self.width as u32, self.height as u32)
    }
}

fn project(d: &Detection, p: Vector3<f64>) -> [f64; 2] {
    let k = &d.cloud.intrinsics;
    [k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy]
}

const PLUS: [u8; 3] = [255, 60, 40];
const MINUS: [u8; 3] = [40, 140, 255];
const AXIS: [u8; 3] = [255, 230, 0];

/// The colour image with the segments tinted, every valid handle's l+ (red)
/// and l- (blue), and the top five handles' closing axes (yellow) with rank.
pub fn overlay(frame: &Frame, d: &Detection) -> Canvas {
    let mut canvas = Canvas::from_frame(frame);
    for (i, &label) in d.segmentation.labels.iter().enumerate() {
        if label != UNSEGMENTED {
            canvas.blend(i, palette(label), 0.3);
        }
    }
    for c in d.handles() {
        if let Some([plus, minus]) = c.lines {
            canvas.line(plus.start, plus.end, PLUS, 2);
            canvas.line(minus.start, minus.end, MINUS, 2);
        }
    }
    for c in d.handles().take(5) {
        let (center, closing) = (Vector3::from(c.center), Vector3::from(c.closing));
        let half = c.width / 2.0 + 0.01;
        let (a, b) = (
            project(d, center - closing * half),
            project(d, center + closing * half),
        );
        canvas.line(a, b, AXIS, 3);
        let rank = c.rank.unwrap_or(0);
        canvas.number(b[0] as i64 + 4, b[1] as i64 - 5, rank, AXIS, 2);
    }
    canvas
}

/// The paper's Fig. 4 panels: (file name, picture).
pub fn debug_panels(
    frame: &Frame,
    detector: &super::Detector,
    d: &Detection,
) -> Vec<(&'static str, Canvas)> {
    let (w, h) = (frame.width() as usize, frame.height() as usize);
    let mut segments = Canvas::new(w, h, [0, 0, 0]);
    for (i, &label) in d.segmentation.labels.iter().enumerate() {
        if label != UNSEGMENTED {
            segments.blend(i, palette(label), 1.0);
        }
    }
    let mask = |m: &dyn Fn(usize) -> bool| {
        let mut c = Canvas::new(w, h, [0, 0, 0]);
        (0..w * h)
            .filter(|&i| m(i))
            .for_each(|i| c.blend(i, [255, 255, 255], 1.0));
        c
    };
    let canny = mask(&|i| d.edges.color[i]);
    let depth = mask(&|i| d.edges.depth[i] != 0);
    let mut boundary = Canvas::new(w, h, [0, 0, 0]);
    for s in &d.segmentation.segments {
        for &i in &s.boundary {
            boundary.blend(i as usize, palette(s.id), 1.0);
        }
    }
    let mut merged = Canvas::new(w, h, [0, 0, 0]);
    for l in &d.boundaries {
        for (side, color) in l.sides.iter().zip([PLUS, MINUS]) {
            for p in &side.kept {
                merged.put(p[0] as i64, p[1] as i64, color);
            }
        }
    }
    let mut lines = Canvas::from_frame(frame);
    for c in &d.candidates {
        if let Some([plus, minus]) = c.lines {
            let dim = if c.pass_parallel { 1.0 } else { 0.4 };
            let shade = |k: [u8; 3]| k.map(|v| (v as f64 * dim) as u8);
            lines.line(plus.start, plus.end, shade(PLUS), 1);
            lines.line(minus.start, minus.end, shade(MINUS), 1);
        }
    }
    let mut occlusion = Canvas::from_frame(frame);
    for c in &d.candidates {
        let hyp = &d.hypotheses[c.id];
        let color = if c.pass_occlusion {
            [60, 220, 60]
        } else {
            [255, 40, 40]
        };
        for b in super::occlusion::swept_boxes(hyp, c.contacts, &detector.hand, &detector.config) {
            let corners: Vec<[f64; 2]> = (0..8)
                .map(|k| {
                    let local = Vector3::new(
                        if k & 1 == 0 { b.lo.x } else { b.hi.x },
                        if k & 2 == 0 { b.lo.y } else { b.hi.y },
                        if k & 4 == 0 { b.lo.z } else { b.hi.z },
                    );
                    project(d, hyp.frame.to_camera(local))
                })
                .collect();
            for (a, b2) in [
                (0, 1),
                (1, 3),
                (3, 2),
                (2, 0),
                (4, 5),
                (5, 7),
                (7, 6),
                (6, 4),
                (0, 4),
                (1, 5),
                (2, 6),
                (3, 7),
            ] {
                occlusion.line(corners[a], corners[b2], color, 1);
            }
        }
    }
    vec![
        ("segments.png", segments),
        ("canny.png", canny),
        ("depth_edges.png", depth),
        ("segment_boundary.png", boundary),
        ("merged_edges.png", merged),
        ("lines.png", lines),
        ("occlusion.png", occlusion),
    ]
}
