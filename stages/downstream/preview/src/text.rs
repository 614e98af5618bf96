//! The final RGB canvas and its 2D primitives: filled rectangles and text in the embedded
//! public-domain 8x8 bitmap font (font8x8), scaled by whole pixels; no system fonts.

use font8x8::legacy::BASIC_LEGACY;

/// Glyph cell of the unscaled font, pixels.
pub const GLYPH_PX: usize = 8;

/// An RGB8 image, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Canvas {
    /// Width, pixels.
    pub width_px: usize,
    /// Height, pixels.
    pub height_px: usize,
    /// RGB bytes, 3 per pixel, row-major.
    pub rgb: Vec<u8>,
}

impl Canvas {
    /// A canvas filled with `colour`.
    pub fn new(width_px: usize, height_px: usize, colour: [u8; 3]) -> Self {
        let mut rgb = Vec::with_capacity(width_px * height_px * 3);
        for _ in 0..width_px * height_px {
            rgb.extend_from_slice(&colour);
        }
        Self {
            width_px,
            height_px,
            rgb,
        }
    }

    /// The colour at `(x, y)`; `None` outside the canvas.
    pub fn get(&self, x: usize, y: usize) -> Option<[u8; 3]> {
        if x >= self.width_px || y >= self.height_px {
            return None;
        }
        let i = (y * self.width_px + x) * 3;
        Some([self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]])
    }

    /// Sets the pixel at `(x, y)`; a no-op outside the canvas.
    pub fn put(&mut self, x: usize, y: usize, colour: [u8; 3]) {
        if x < self.width_px && y < self.height_px {
            let i = (y * self.width_px + x) * 3;
            self.rgb[i..i + 3].copy_from_slice(&colour);
        }
    }

    /// Fills `[x, x + w) x [y, y + h)`, clipped to the canvas.
    pub fn fill_rect(&mut self, x: usize, y: usize, w: usize, h: usize, colour: [u8; 3]) {
        for yy in y..(y + h).min(self.height_px) {
            for xx in x..(x + w).min(self.width_px) {
                self.put(xx, yy, colour);
            }
        }
    }

    /// Draws `text` with its top-left corner at `(x, y)`, each font pixel `scale` x `scale`;
    /// `bold` doubles every stroke one pixel to the right. Returns the advance width.
    pub fn text(
        &mut self,
        x: usize,
        y: usize,
        text: &str,
        scale: usize,
        colour: [u8; 3],
        bold: bool,
    ) -> usize {
        let mut pen = x;
        for ch in text.chars() {
            let glyph = BASIC_LEGACY[ascii_of(ch) as usize];
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..GLYPH_PX {
                    // font8x8 rows store the leftmost pixel in the lowest bit.
                    if bits & (1 << col) == 0 {
                        continue;
                    }
                    let px = pen + col * scale;
                    let py = y + row * scale;
                    let w = scale + usize::from(bold);
                    self.fill_rect(px, py, w, scale, colour);
                }
            }
            pen += GLYPH_PX * scale;
        }
        pen - x
    }
}

/// Width of `text` drawn at `scale`, pixels.
pub fn text_width_px(text: &str, scale: usize) -> usize {
    text.chars().count() * GLYPH_PX * scale
}

/// The font covers ASCII only: typographic punctuation maps to its ASCII look-alike, anything
/// else to `?`, so a sentence never loses its shape.
fn ascii_of(ch: char) -> u8 {
    match ch {
        ' '..='~' => ch as u8,
        '\u{2018}' | '\u{2019}' | '\u{201B}' | '\u{2032}' => b'\'',
        '\u{201C}' | '\u{201D}' | '\u{201F}' | '\u{2033}' => b'"',
        '\u{2010}'..='\u{2015}' | '\u{2212}' => b'-',
        '\u{2026}' => b'.',
        '\u{00A0}' | '\t' | '\n' | '\r' => b' ',
        '\u{00B7}' | '\u{2022}' => b'*',
        '\u{00C0}'..='\u{00C5}' => b'A',
        '\u{00E0}'..='\u{00E5}' => b'a',
        '\u{00C8}'..='\u{00CB}' => b'E',
        '\u{00E8}'..='\u{00EB}' => b'e',
        '\u{00EC}'..='\u{00EF}' => b'i',
        '\u{00F2}'..='\u{00F6}' => b'o',
        '\u{00F9}'..='\u{00FC}' => b'u',
        '\u{00E7}' => b'c',
        '\u{00F1}' => b'n',
        _ => b'?',
    }
}

/// Greedy word wrap at `max_chars` per line; a word longer than a line is cut.
pub fn wrap(text: &str, max_chars: usize) -> Vec<String> {
    let max_chars = max_chars.max(1);
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        let mut word: &str = word;
        loop {
            let len = line.chars().count();
            let wlen = word.chars().count();
            let need = if len == 0 { wlen } else { len + 1 + wlen };
            if need <= max_chars {
                if len > 0 {
                    line.push(' ');
                }
                line.push_str(word);
                break;
            }
            if len > 0 {
                lines.push(std::mem::take(&mut line));
                continue;
            }
            // A word alone longer than the line: cut it.
            let cut = word
                .char_indices()
                .nth(max_chars)
                .map_or(word.len(), |(i, _)| i);
            lines.push(word[..cut].to_string());
            word = &word[cut..];
            if word.is_empty() {
                break;
            }
        }
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_renders_non_empty_inside_its_box() {
        let mut c = Canvas::new(200, 40, [255; 3]);
        let w = c.text(4, 4, "Grasp the mug", 2, [0, 0, 0], false);
        assert_eq!(w, text_width_px("Grasp the mug", 2));
        let dark: Vec<(usize, usize)> = (0..40)
            .flat_map(|y| (0..200).map(move |x| (x, y)))
            .filter(|&(x, y)| c.get(x, y) == Some([0, 0, 0]))
            .collect();
        assert!(dark.len() > 100, "{}", dark.len());
        assert!(
            dark.iter()
                .all(|&(x, y)| (4..4 + w).contains(&x) && (4..20).contains(&y))
        );
        // A space draws nothing; an unknown character draws the question mark.
        let mut blank = Canvas::new(16, 16, [255; 3]);
        blank.text(0, 0, " ", 2, [0, 0, 0], false);
        assert!(blank.rgb.iter().all(|&v| v == 255));
        assert_eq!(ascii_of('\u{4E2D}'), b'?');
        assert_eq!(ascii_of('\u{2019}'), b'\'');
    }

    #[test]
    fn wrap_keeps_words_and_line_lengths() {
        let lines = wrap("pick up the mug by its handle please", 12);
        assert_eq!(lines, ["pick up the", "mug by its", "handle", "please"]);
        assert_eq!(wrap("abcdefghij", 4), ["abcd", "efgh", "ij"]);
        assert!(wrap("   ", 5).is_empty());
    }
}
