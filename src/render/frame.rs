//! RGB frames: tiling several into one picture and labelling them.

use plotters::prelude::*;

use crate::publish::register_font;

/// An 8-bit RGB image, rows top to bottom.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

impl Frame {
    /// A `width` × `height` frame of one colour.
    pub fn filled(width: usize, height: usize, color: [u8; 3]) -> Self {
        Self {
            width,
            height,
            rgb: color.repeat(width * height),
        }
    }

    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// Copies `tile` in with its top-left corner at (x, y); what falls outside is cut off.
    pub fn blit(&mut self, tile: &Frame, x: usize, y: usize) {
        let columns = tile.width.min(self.width.saturating_sub(x));
        if columns == 0 {
            return;
        }
        for row in 0..tile.height.min(self.height.saturating_sub(y)) {
            let to = 3 * ((y + row) * self.width + x);
            let from = 3 * row * tile.width;
            self.rgb[to..to + 3 * columns].copy_from_slice(&tile.rgb[from..from + 3 * columns]);
        }
    }

    /// Writes `lines` top-left on a bar of `color` across the frame's width, over the picture.
    pub fn label(&mut self, lines: &[String], color: [u8; 3]) {
        let (size, bar) = label_bar(self.height, lines.len());
        self.draw_bar(lines, color, size, bar);
    }

    /// The frame under a bar of `color` with `lines` on it: the label hides nothing of the picture.
    pub fn labelled_above(&self, lines: &[String], color: [u8; 3]) -> Frame {
        let (size, bar) = label_bar(self.height, lines.len());
        let mut out = Frame::filled(self.width, self.height + bar, color);
        out.blit(self, 0, bar);
        out.draw_bar(lines, color, size, bar);
        out
    }

    fn draw_bar(&mut self, lines: &[String], color: [u8; 3], size: u32, bar: usize) {
        register_font();
        let (w, h) = (self.width as u32, self.height as u32);
        let root = BitMapBackend::with_buffer(&mut self.rgb, (w, h)).into_drawing_area();
        let [r, g, b] = color;
        let drawn = root
            .draw(&Rectangle::new(
                [(0, 0), (w as i32, bar as i32)],
                RGBColor(r, g, b).filled(),
            ))
            .and_then(|_| {
                lines.iter().enumerate().try_for_each(|(i, line)| {
                    let font = ("sans-serif", size).into_font().color(&WHITE);
                    root.draw(&Text::new(line.as_str(), (4, 2 + i as i32 * (size as i32 + 2)), font))
                })
            })
            .and_then(|_| root.present());
        // Drawing into memory with a font the binary carries has nothing to fail on.
        drawn.expect("labels draw into an in-memory frame");
    }
}

/// The font size and the bar's height in pixels for `lines` lines on a picture `height` high.
fn label_bar(height: usize, lines: usize) -> (u32, usize) {
    let size = ((height as f64 / 11.0).round() as u32).clamp(10, 18);
    (size, lines * (size as usize + 2) + 3)
}

/// The frames side by side, `columns` to a row, on a white ground with `gap` pixels between
/// them; all frames must be of one size, and there must be at least one.
pub fn tile(frames: &[&Frame], columns: usize, gap: usize) -> Frame {
    assert!(!frames.is_empty(), "tile needs a frame");
    let (w, h) = (frames[0].width, frames[0].height);
    debug_assert!(frames.iter().all(|f| (f.width, f.height) == (w, h)));
    let columns = columns.clamp(1, frames.len());
    let rows = frames.len().div_ceil(columns);
    let mut out = Frame::filled(
        columns * w + (columns - 1) * gap,
        rows * h + (rows - 1) * gap,
        [255, 255, 255],
    );
    for (i, frame) in frames.iter().enumerate() {
        out.blit(frame, (i % columns) * (w + gap), (i / columns) * (h + gap));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_label_above_keeps_the_whole_picture_below_it() {
        let frame = Frame::filled(40, 30, [9, 9, 9]);
        let (_, bar) = label_bar(30, 2);
        let out = frame.labelled_above(&["a".into(), "b".into()], [200, 0, 0]);
        assert_eq!((out.width, out.height), (40, 30 + bar));
        assert_eq!(out.pixel(39, 0), [200, 0, 0]);
        assert_eq!(out.pixel(0, bar), [9, 9, 9]);
        assert_eq!(out.pixel(39, 30 + bar - 1), [9, 9, 9]);
    }

    #[test]
    fn tiles_land_where_their_index_says() {
        let colors = [[255, 0, 0], [0, 255, 0], [0, 0, 255]];
        let frames: Vec<Frame> = colors.iter().map(|&c| Frame::filled(4, 2, c)).collect();
        let refs: Vec<&Frame> = frames.iter().collect();
        let grid = tile(&refs, 2, 1);
        assert_eq!((grid.width, grid.height), (9, 5));
        assert_eq!(grid.pixel(0, 0), colors[0]);
        assert_eq!(grid.pixel(5, 1), colors[1]);
        assert_eq!(grid.pixel(3, 4), colors[2]);
        assert_eq!(grid.pixel(4, 0), [255, 255, 255], "the gap between columns");
        assert_eq!(grid.pixel(8, 4), [255, 255, 255], "the empty fourth cell");
    }

    #[test]
    fn a_label_draws_its_bar_and_text() {
        let mut frame = Frame::filled(160, 120, [0, 0, 0]);
        frame.label(&["3  0.42 m/s".into()], [0, 128, 0]);
        let right_of_text: Vec<[u8; 3]> = (100..160).map(|x| frame.pixel(x, 6)).collect();
        assert!(
            right_of_text.iter().all(|&p| p == [0, 128, 0]),
            "the bar spans the width"
        );
        let text_row: Vec<[u8; 3]> = (0..60).map(|x| frame.pixel(x, 8)).collect();
        assert!(text_row.iter().any(|p| p[0] > 128), "white text on the bar");
        assert_eq!(frame.pixel(80, 100), [0, 0, 0], "the picture below is untouched");
    }
}
