//! A small RGB8 canvas for the pictures people look at: overlays, debug
//! panels, contact sheets.

use super::Frame;
use super::frame::encode_rgb_png;

/// An RGB8 image to draw on.
#[derive(Clone, Debug)]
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

    /// A line of the given thickness (px). Our own rather than imageproc's:
    /// that would bring a second large dependency tree for these 15 lines.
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
