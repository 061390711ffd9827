//! Pictures of a detection, as in the paper's figures: `overlay.png` (segments
//! tinted, the boundary lines of every valid handle, the top five handles
//! with their closing axis and rank) and the Fig. 4 debug panels.

use super::Detection;
use super::segments::UNSEGMENTED;
use crate::sensor::Frame;
pub use crate::sensor::canvas::{Canvas, palette};
use nalgebra::Vector3;

fn project(d: &Detection, p: Vector3<f64>) -> [f64; 2] {
    d.cloud.intrinsics.pixel(&p)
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
    closing_axes(&mut canvas, &d.cloud.intrinsics, d.handles().take(5));
    canvas
}

/// Each handle's closing axis across its width (yellow), and its rank.
pub fn closing_axes<'a>(
    canvas: &mut Canvas,
    k: &crate::sensor::Intrinsics,
    handles: impl Iterator<Item = &'a super::Candidate>,
) {
    for c in handles {
        let (center, closing) = (Vector3::from(c.center), Vector3::from(c.closing));
        let half = c.width / 2.0 + 0.01;
        let (a, b) = (
            k.pixel(&(center - closing * half)),
            k.pixel(&(center + closing * half)),
        );
        canvas.line(a, b, AXIS, 3);
        let rank = c.rank.unwrap_or(0);
        canvas.number(b[0] as i64 + 4, b[1] as i64 - 5, rank, AXIS, 2);
    }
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
            let corners: Vec<[f64; 2]> = b
                .corners()
                .iter()
                .map(|&local| project(d, hyp.frame.to_camera(local)))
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
