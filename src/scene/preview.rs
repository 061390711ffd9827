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
        // image's area-averaging thumbnail, not nearest-pixel sampling.
        let full = image::RgbImage::from_raw(img.width as u32, img.height as u32, img.rgb.clone())
            .expect("a canvas holds width x height RGB pixels");
        let small = image::imageops::thumbnail(&full, w as u32, h as u32);
        for (x, y, p) in small.enumerate_pixels() {
            sheet.put(x0 as i64 + x as i64, y0 as i64 + y as i64, p.0);
        }
        sheet.number(x0 as i64 + 6, y0 as i64 + 6, *index, [255, 255, 255], 3);
    }
    sheet
}
