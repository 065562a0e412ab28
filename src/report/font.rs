//! An embedded 5 x 9 bitmap font for plot labels, so the report needs no font files or crates.
//!
//! Each glyph is 5 pixels wide and 9 rows tall: rows 0..7 hold capitals and digits (the
//! baseline is under row 6), rows 7..9 hold descenders (g, j, p, q, y, comma). Characters advance
//! by 6 pixels, so one blank column separates neighbours. Glyphs are drawn unscaled or as
//! `scale` x `scale` blocks per font pixel; no smoothing, so text stays crisp at any scale.
//!
//! The glyphs are drawn below as ASCII art ('#' = ink) and turned into bit rows at compile
//! time, so a malformed picture is a build error rather than a missing letter at run time.

use super::canvas::{Canvas, Rgba};

/// Width of a glyph in font pixels.
pub const GLYPH_WIDTH: u32 = 5;
/// Height of a glyph in font pixels, descenders included.
pub const GLYPH_HEIGHT: u32 = 9;
/// Height of capitals and digits in font pixels (rows 0..7); used to centre text on a tick.
pub const CAP_HEIGHT: u32 = 7;
/// Horizontal distance between the starts of neighbouring characters, in font pixels.
pub const ADVANCE: u32 = 6;

/// The first and last code points with a glyph (printable ASCII).
const FIRST: u8 = b' ';
const LAST: u8 = b'~';
const GLYPH_COUNT: usize = (LAST - FIRST) as usize + 1;
/// Glyphs per band of the art below; each band is a header line naming its characters (at
/// columns 0, 6, 12, ...) followed by `GLYPH_HEIGHT` rows of pictures.
const PER_BAND: usize = 16;
const BAND_LINES: usize = 1 + GLYPH_HEIGHT as usize;
/// Characters drawn for code points without a glyph (non-ASCII, control characters).
const FALLBACK: u8 = b'?';

/// One glyph: a row per entry, bit 4 is the leftmost pixel.
pub type Glyph = [u8; GLYPH_HEIGHT as usize];

#[rustfmt::skip]
const ART: &str = r#"
      !     "     #     $     %     &     '     (     )     *     +     ,     -     .     /
..... ..#.. .#.#. .#.#. ..#.. ##... .##.. ..#.. ...#. .#... ..... ..... ..... ..... ..... ....#
..... ..#.. .#.#. .#.#. .#### ##..# #..#. ..#.. ..#.. ..#.. ..#.. ..#.. ..... ..... ..... ....#
..... ..#.. .#.#. ##### #.#.. ...#. #.#.. .#... .#... ...#. #.#.# ..#.. ..... ..... ..... ...#.
..... ..#.. ..... .#.#. .###. ..#.. .#... ..... .#... ...#. .###. ##### ..... ##### ..... ..#..
..... ..#.. ..... ##### ..#.# .#... #.#.# ..... .#... ...#. #.#.# ..#.. ..... ..... ..... .#...
..... ..... ..... .#.#. ####. #..## #..#. ..... ..#.. ..#.. ..#.. ..#.. .##.. ..... .##.. #....
..... ..#.. ..... .#.#. ..#.. ...## .##.# ..... ...#. .#... ..... ..... .##.. ..... .##.. #....
..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..#.. ..... ..... .....
..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... .#... ..... ..... .....
0     1     2     3     4     5     6     7     8     9     :     ;     <     =     >     ?
.###. ..#.. .###. ##### ...#. ##### ..##. ##### .###. .###. ..... ..... ...#. ..... .#... .###.
#...# .##.. #...# ...#. ..##. #.... .#... ....# #...# #...# .##.. .##.. ..#.. ..... ..#.. #...#
#..## ..#.. ....# ..#.. .#.#. ####. #.... ...#. #...# #...# .##.. .##.. .#... ##### ...#. ....#
#.#.# ..#.. ...#. ...#. #..#. ....# ####. ..#.. .###. .#### ..... ..... #.... ..... ....# ...#.
##..# ..#.. ..#.. ....# ##### ....# #...# .#... #...# ....# ..... ..... .#... ##### ...#. ..#..
#...# ..#.. .#... #...# ...#. #...# #...# .#... #...# ...#. .##.. .##.. ..#.. ..... ..#.. .....
.###. .###. ##### .###. ...#. .###. .###. .#... .###. .##.. .##.. .##.. ...#. ..... .#... ..#..
..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..#.. ..... ..... ..... .....
..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... .#... ..... ..... ..... .....
@     A     B     C     D     E     F     G     H     I     J     K     L     M     N     O
.###. .###. ####. .###. ###.. ##### ##### .###. #...# .###. ..### #...# #.... #...# #...# .###.
#...# #...# #...# #...# #..#. #.... #.... #...# #...# ..#.. ...#. #..#. #.... ##.## #...# #...#
#.### #...# #...# #.... #...# #.... #.... #.... #...# ..#.. ...#. #.#.. #.... #.#.# ##..# #...#
#.#.# ##### ####. #.... #...# ####. ####. #.### ##### ..#.. ...#. ##... #.... #.#.# #.#.# #...#
#.### #...# #...# #.... #...# #.... #.... #...# #...# ..#.. ...#. #.#.. #.... #...# #..## #...#
#.... #...# #...# #...# #..#. #.... #.... #...# #...# ..#.. #..#. #..#. #.... #...# #...# #...#
.#### #...# ####. .###. ###.. ##### #.... .#### #...# .###. .##.. #...# ##### #...# #...# .###.
..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... .....
..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... .....
P     Q     R     S     T     U     V     W     X     Y     Z     [     \     ]     ^     _
####. .###. ####. .#### ##### #...# #...# #...# #...# #...# ##### .###. #.... .###. ..#.. .....
#...# #...# #...# #.... ..#.. #...# #...# #...# #...# #...# ....# .#... #.... ...#. .#.#. .....
#...# #...# #...# #.... ..#.. #...# #...# #...# .#.#. .#.#. ...#. .#... .#... ...#. #...# .....
####. #...# ####. .###. ..#.. #...# #...# #.#.# ..#.. ..#.. ..#.. .#... ..#.. ...#. ..... .....
#.... #.#.# #.#.. ....# ..#.. #...# #...# #.#.# .#.#. ..#.. .#... .#... ...#. ...#. ..... .....
#.... #..#. #..#. ....# ..#.. #...# .#.#. #.#.# #...# ..#.. #.... .#... ....# ...#. ..... .....
#.... .##.# #...# ####. ..#.. .###. ..#.. .#.#. #...# ..#.. ##### .###. ....# .###. ..... .....
..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... #####
..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... ..... .....
`     a     b     c     d     e     f     g     h     i     j     k     l     m     n     o
.#... ..... #.... ..... ....# ..... ..##. ..... #.... ..#.. ...#. #.... .##.. ..... ..... .....
..#.. ..... #.... ..... ....# ..... .#..# ..... #.... ..... ..... #.... ..#.. ..... ..... .....
...#. .###. #.##. .###. .##.# .###. .#... .#### #.##. .##.. ..##. #..#. ..#.. ##.#. #.##. .###.
..... ....# ##..# #.... #..## #...# ###.. #...# ##..# ..#.. ...#. #.#.. ..#.. #.#.# ##..# #...#
..... .#### #...# #.... #...# ##### .#... #...# #...# ..#.. ...#. ##... ..#.. #.#.# #...# #...#
..... #...# #...# #...# #...# #.... .#... .#### #...# ..#.. ...#. #.#.. ..#.. #.#.# #...# #...#
..... .#### ####. .###. .#### .###. .#... ....# #...# .###. ...#. #..#. .###. #.#.# #...# .###.
..... ..... ..... ..... ..... ..... ..... #...# ..... ..... #..#. ..... ..... ..... ..... .....
..... ..... ..... ..... ..... ..... ..... .###. ..... ..... .##.. ..... ..... ..... ..... .....
p     q     r     s     t     u     v     w     x     y     z     {     |     }     ~
..... ..... ..... ..... .#... ..... ..... ..... ..... ..... ..... ...## ..#.. ##... .....
..... ..... ..... ..... .#... ..... ..... ..... ..... ..... ..... ..#.. ..#.. ..#.. .....
#.##. .##.# #.##. .#### ###.. #...# #...# #...# #...# #...# ##### ..#.. ..#.. ..#.. .#...
##..# #..## ##..# #.... .#... #...# #...# #...# .#.#. #...# ...#. .#... ..#.. ...#. #.#.#
#...# #...# #.... .###. .#... #...# #...# #.#.# ..#.. #...# ..#.. ..#.. ..#.. ..#.. ...#.
#...# #...# #.... ....# .#..# #..## .#.#. #.#.# .#.#. #..## .#... ..#.. ..#.. ..#.. .....
####. .#### #.... ####. ..##. .##.# ..#.. .#.#. #...# .##.# ##### ...## ..#.. ##... .....
#.... ....# ..... ..... ..... ..... ..... ..... ..... ....# ..... ..... ..#.. ..... .....
#.... ....# ..... ..... ..... ..... ..... ..... ..... .###. ..... ..... ..... ..... .....
"#;

/// The font, decoded from [`ART`] when the crate is compiled.
const FONT: [Glyph; GLYPH_COUNT] = parse_art(ART.as_bytes());

/// Lines of the art: an empty first line (after the opening quote), then the bands.
const ART_LINES: usize = 1 + GLYPH_COUNT.div_ceil(PER_BAND) * BAND_LINES;

/// Start offsets of the lines of `art`, found in one pass (const evaluation is slow, and a
/// scan per glyph row would trip the compiler's long-evaluation lint).
const fn line_starts(art: &[u8]) -> [usize; ART_LINES] {
    let mut starts = [0usize; ART_LINES];
    let mut line = 1;
    let mut i = 0;
    while i < art.len() && line < ART_LINES {
        if art[i] == b'\n' {
            starts[line] = i + 1;
            line += 1;
        }
        i += 1;
    }
    if line < ART_LINES {
        panic!("font art has too few lines");
    }
    starts
}

/// Decodes the ASCII-art font, checking that every band names the characters it should.
const fn parse_art(art: &[u8]) -> [Glyph; GLYPH_COUNT] {
    let mut font = [[0u8; GLYPH_HEIGHT as usize]; GLYPH_COUNT];
    let lines = line_starts(art);
    let mut g = 0;
    while g < GLYPH_COUNT {
        let band = g / PER_BAND;
        let column = (g % PER_BAND) * ADVANCE as usize;
        // Line 0 is the empty line after the opening quote.
        let header = lines[1 + band * BAND_LINES];
        if header + column >= art.len() || art[header + column] != FIRST + g as u8 {
            panic!("font art: a band header does not name the expected character");
        }
        let mut row = 0;
        while row < GLYPH_HEIGHT as usize {
            let start = lines[2 + band * BAND_LINES + row] + column;
            let mut bits = 0u8;
            let mut x = 0;
            while x < GLYPH_WIDTH as usize {
                bits <<= 1;
                // `slice::get` is not const; an index past the end is a malformed row.
                let byte = if start + x < art.len() { art[start + x] } else { 0 };
                match byte {
                    b'#' => bits |= 1,
                    b'.' => {}
                    _ => panic!("font art: a glyph row is not 5 of '#' or '.'"),
                }
                x += 1;
            }
            font[g][row] = bits;
            row += 1;
        }
        g += 1;
    }
    font
}

/// The glyph drawn for `c`: its own for printable ASCII, otherwise the '?' glyph.
pub fn glyph(c: char) -> &'static Glyph {
    let code = u32::from(c);
    let index = if (u32::from(FIRST)..=u32::from(LAST)).contains(&code) {
        code - u32::from(FIRST)
    } else {
        u32::from(FALLBACK - FIRST)
    };
    &FONT[index as usize]
}

/// Whether font pixel (`col`, `row`) of a glyph is ink.
fn ink(glyph: &Glyph, col: u32, row: u32) -> bool {
    glyph[row as usize] & (1 << (GLYPH_WIDTH - 1 - col)) != 0
}

/// Width in canvas pixels of `text` drawn at `scale` (no trailing gap after the last glyph).
pub fn text_width(text: &str, scale: u32) -> u32 {
    let n = text.chars().count() as u32;
    if n == 0 {
        0
    } else {
        (n * ADVANCE - (ADVANCE - GLYPH_WIDTH)) * scale.max(1)
    }
}

/// Height in canvas pixels of a line of text at `scale`, descenders included.
pub fn text_height(scale: u32) -> u32 {
    GLYPH_HEIGHT * scale.max(1)
}

/// Draws `text` with its top-left corner at (`x`, `y`); pixels off the canvas are dropped.
/// Each font pixel becomes a `scale` x `scale` block (0 is treated as 1).
pub fn draw_text(canvas: &mut Canvas, x: i32, y: i32, text: &str, colour: Rgba, scale: u32) {
    // i64 so that text placed near the ends of the i32 range cannot overflow.
    let s = i64::from(scale.max(1));
    for (i, c) in text.chars().enumerate() {
        let gx = i64::from(x) + i as i64 * i64::from(ADVANCE) * s;
        let g = glyph(c);
        for row in 0..GLYPH_HEIGHT {
            for col in 0..GLYPH_WIDTH {
                if ink(g, col, row) {
                    let (px, py) = (gx + i64::from(col) * s, i64::from(y) + i64::from(row) * s);
                    canvas.fill_block(px, py, s, colour);
                }
            }
        }
    }
}

/// Draws `text` turned 90 degrees anticlockwise, reading from bottom to top (the usual y-axis
/// title). (`x`, `y`) is the bottom-left corner of the turned text: it covers
/// `x .. x + text_height(scale)` and `y - text_width(text, scale) .. y`.
pub fn draw_text_up(canvas: &mut Canvas, x: i32, y: i32, text: &str, colour: Rgba, scale: u32) {
    let s = i64::from(scale.max(1));
    for (i, c) in text.chars().enumerate() {
        // Distance along the text from its start (the bottom end) to this glyph.
        let along = i as i64 * i64::from(ADVANCE) * s;
        let g = glyph(c);
        for row in 0..GLYPH_HEIGHT {
            for col in 0..GLYPH_WIDTH {
                if ink(g, col, row) {
                    // Turning anticlockwise maps "right along the text" to "up" and "down the
                    // glyph" to "right".
                    let px = i64::from(x) + i64::from(row) * s;
                    let py = i64::from(y) - along - (i64::from(col) + 1) * s;
                    canvas.fill_block(px, py, s, colour);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::canvas::{BLACK, WHITE};

    fn ink_count(g: &Glyph) -> u32 {
        g.iter().map(|r| r.count_ones()).sum()
    }

    #[test]
    fn glyph_a_is_not_blank() {
        let a = glyph('A');
        assert!(ink_count(a) > 10);
        // The crossbar of an A is a full row.
        assert_eq!(a[3], 0b11111);
    }

    #[test]
    fn every_printable_glyph_is_defined_and_distinct() {
        let mut seen = std::collections::HashMap::new();
        for code in 33u8..=126 {
            let g = glyph(code as char);
            assert!(ink_count(g) > 0, "glyph {:?} is blank", code as char);
            assert!(
                g.iter().all(|&r| r < 32),
                "glyph {:?} is wider than 5",
                code as char
            );
            if let Some(other) = seen.insert(*g, code) {
                panic!("glyphs {:?} and {:?} are identical", other as char, code as char);
            }
        }
        assert_eq!(ink_count(glyph(' ')), 0);
    }

    #[test]
    fn unknown_characters_fall_back_to_question_mark() {
        assert_eq!(glyph('\u{e9}'), glyph('?'));
        assert_eq!(glyph('\n'), glyph('?'));
    }

    #[test]
    fn text_width_counts_characters_not_bytes() {
        assert_eq!(text_width("", 2), 0);
        assert_eq!(text_width("A", 1), 5);
        assert_eq!(text_width("AB", 1), 11);
        assert_eq!(text_width("AB", 3), 33);
        assert_eq!(text_width("\u{e9}\u{e9}", 1), 11);
    }

    #[test]
    fn drawn_text_stays_inside_its_box() {
        let mut c = Canvas::new(40, 30, WHITE);
        draw_text(&mut c, 3, 4, "Ag", BLACK, 2);
        let (w, h) = (text_width("Ag", 2) as i32, text_height(2) as i32);
        let mut inked = 0;
        for y in 0..30 {
            for x in 0..40 {
                if c.pixel(x, y) == Some(BLACK) {
                    inked += 1;
                    assert!((3..3 + w).contains(&x) && (4..4 + h).contains(&y), "({x}, {y})");
                }
            }
        }
        assert!(inked > 0);
    }

    #[test]
    fn turned_text_stays_inside_its_box() {
        let mut c = Canvas::new(30, 40, WHITE);
        draw_text_up(&mut c, 2, 35, "Ag", BLACK, 2);
        let (w, h) = (text_width("Ag", 2) as i32, text_height(2) as i32);
        let mut inked = 0;
        for y in 0..40 {
            for x in 0..30 {
                if c.pixel(x, y) == Some(BLACK) {
                    inked += 1;
                    assert!((2..2 + h).contains(&x) && (35 - w..35).contains(&y), "({x}, {y})");
                }
            }
        }
        assert!(inked > 0);
    }

    #[test]
    fn text_off_the_canvas_does_not_panic() {
        let mut c = Canvas::new(10, 10, WHITE);
        draw_text(&mut c, -1000, i32::MAX - 5, "far away", BLACK, 4);
        draw_text(&mut c, i32::MIN, i32::MIN, "far away", BLACK, 4);
        draw_text_up(&mut c, i32::MAX, 5, "far away", BLACK, 4);
        assert!((0..10).all(|y| (0..10).all(|x| c.pixel(x, y) == Some(WHITE))));
    }
}
