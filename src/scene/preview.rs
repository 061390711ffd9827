//! Pictures of scenes: people want to look at their scenes before they trust numbers.

use crate::sensor::canvas::Canvas;

/// A contact sheet: the images in a grid of `columns`, each shrunk by
/// `1/scale` and labelled with its scene index.
pub fn contact_sheet(images: &[(usize, Canvas)], columns: usize, scale: usize) -> Canvas {
    let (w, h) = images
        .first()
        .map_or((1, 1), |(_, c)| (c.width / scale, c.height / scale));
    let rows = images.len().div_ceil(columns).max(1);
    let gap = 4;
    let mut sheet = Canvas::new(
        columns * (w + gap) + gap,
        rows * (h + gap) + gap,
        [30, 30, 30],
    );
    for (k, (index, img)) in images.iter().enumerate() {
        let (x0, y0) = (
            gap + (k % columns) * (w + gap),
            gap + (k / columns) * (h + gap),
        );
        for y in 0..h {
            for x in 0..w {
                let i = 3
                    * ((y * scale).min(img.height - 1) * img.width
                        + (x * scale).min(img.width - 1));
                sheet.put(
                    (x0 + x) as i64,
                    (y0 + y) as i64,
                    [img.rgb[i], img.rgb[i + 1], img.rgb[i + 2]],
                );
            }
        }
        sheet.number(x0 as i64 + 6, y0 as i64 + 6, *index, [255, 255, 255], 3);
    }
    sheet
}
