//! Drawing on RGB images for diagnostic plots: lines, crosses, circles and 5×7 bitmap text,
//! clipped at the border.

use super::{Rgb, RgbImage};

fn plot(img: &mut RgbImage, x: i64, y: i64, color: Rgb) {
    if x >= 0 && y >= 0 && (x as usize) < img.width() && (y as usize) < img.height() {
        img.set(x as usize, y as usize, color);
    }
}

/// A one-pixel line from (x0, y0) to (x1, y1) (Bresenham). Non-finite ends draw nothing.
pub fn draw_line(img: &mut RgbImage, from: (f64, f64), to: (f64, f64), color: Rgb) {
    let finite = [from.0, from.1, to.0, to.1]
        .iter()
        .all(|v| v.is_finite() && v.abs() < 1e7);
    if !finite {
        return;
    }
    let (mut x, mut y) = (from.0.round() as i64, from.1.round() as i64);
    let (x1, y1) = (to.0.round() as i64, to.1.round() as i64);
    let (dx, dy) = ((x1 - x).abs(), -(y1 - y).abs());
    let (sx, sy) = (if x < x1 { 1 } else { -1 }, if y < y1 { 1 } else { -1 });
    let mut err = dx + dy;
    loop {
        plot(img, x, y, color);
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

/// A "+" of half size `r` pixels centred at `at`.
pub fn draw_cross(img: &mut RgbImage, at: (f64, f64), r: f64, color: Rgb) {
    draw_line(img, (at.0 - r, at.1), (at.0 + r, at.1), color);
    draw_line(img, (at.0, at.1 - r), (at.0, at.1 + r), color);
}

/// A circle outline of radius `r` pixels centred at `at`.
pub fn draw_circle(img: &mut RgbImage, at: (f64, f64), r: f64, color: Rgb) {
    if !(r.is_finite() && r > 0.0 && r < 1e5) {
        return;
    }
    let steps = ((2.0 * std::f64::consts::PI * r).ceil() as usize).max(8);
    let mut prev = (at.0 + r, at.1);
    for k in 1..=steps {
        let a = 2.0 * std::f64::consts::PI * k as f64 / steps as f64;
        let next = (at.0 + r * a.cos(), at.1 + r * a.sin());
        draw_line(img, prev, next, color);
        prev = next;
    }
}

/// The 5×7 bitmap of a character (rows top to bottom, bit 4 = left column); upper case is
/// drawn as lower case, anything unknown as blank.
fn glyph(c: char) -> [u8; 7] {
    match c.to_ascii_lowercase() {
        '#' => [
            0b01010, 0b01010, 0b11111, 0b01010, 0b11111, 0b01010, 0b01010,
        ],
        '%' => [
            0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011,
        ],
        '(' => [
            0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010,
        ],
        ')' => [
            0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000,
        ],
        ',' => [
            0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b00100, 0b01000,
        ],
        '-' => [
            0b00000, 0b00000, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000,
        ],
        '.' => [
            0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100,
        ],
        '/' => [
            0b00000, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b00000,
        ],
        '0' => [
            0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110,
        ],
        '1' => [
            0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110,
        ],
        '2' => [
            0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111,
        ],
        '3' => [
            0b11110, 0b00001, 0b00001, 0b01110, 0b00001, 0b00001, 0b11110,
        ],
        '4' => [
            0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010,
        ],
        '5' => [
            0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110,
        ],
        '6' => [
            0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110,
        ],
        '7' => [
            0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000,
        ],
        '8' => [
            0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110,
        ],
        '9' => [
            0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100,
        ],
        ':' => [
            0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b01100, 0b00000,
        ],
        '=' => [
            0b00000, 0b00000, 0b11111, 0b00000, 0b11111, 0b00000, 0b00000,
        ],
        'a' => [
            0b00000, 0b00000, 0b01110, 0b00001, 0b01111, 0b10001, 0b01111,
        ],
        'b' => [
            0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b11110,
        ],
        'c' => [
            0b00000, 0b00000, 0b01110, 0b10000, 0b10000, 0b10001, 0b01110,
        ],
        'd' => [
            0b00001, 0b00001, 0b01101, 0b10011, 0b10001, 0b10001, 0b01111,
        ],
        'e' => [
            0b00000, 0b00000, 0b01110, 0b10001, 0b11111, 0b10000, 0b01110,
        ],
        'f' => [
            0b00110, 0b01001, 0b01000, 0b11100, 0b01000, 0b01000, 0b01000,
        ],
        'g' => [
            0b00000, 0b01111, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110,
        ],
        'h' => [
            0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001,
        ],
        'i' => [
            0b00100, 0b00000, 0b01100, 0b00100, 0b00100, 0b00100, 0b01110,
        ],
        'j' => [
            0b00010, 0b00000, 0b00110, 0b00010, 0b00010, 0b10010, 0b01100,
        ],
        'k' => [
            0b10000, 0b10000, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010,
        ],
        'l' => [
            0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110,
        ],
        'm' => [
            0b00000, 0b00000, 0b11010, 0b10101, 0b10101, 0b10001, 0b10001,
        ],
        'n' => [
            0b00000, 0b00000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001,
        ],
        'o' => [
            0b00000, 0b00000, 0b01110, 0b10001, 0b10001, 0b10001, 0b01110,
        ],
        'p' => [
            0b00000, 0b00000, 0b11110, 0b10001, 0b11110, 0b10000, 0b10000,
        ],
        'q' => [
            0b00000, 0b00000, 0b01101, 0b10011, 0b01111, 0b00001, 0b00001,
        ],
        'r' => [
            0b00000, 0b00000, 0b10110, 0b11001, 0b10000, 0b10000, 0b10000,
        ],
        's' => [
            0b00000, 0b00000, 0b01110, 0b10000, 0b01110, 0b00001, 0b11110,
        ],
        't' => [
            0b01000, 0b01000, 0b11100, 0b01000, 0b01000, 0b01001, 0b00110,
        ],
        'u' => [
            0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b10011, 0b01101,
        ],
        'v' => [
            0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100,
        ],
        'w' => [
            0b00000, 0b00000, 0b10001, 0b10001, 0b10101, 0b10101, 0b01010,
        ],
        'x' => [
            0b00000, 0b00000, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001,
        ],
        'y' => [
            0b00000, 0b00000, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110,
        ],
        'z' => [
            0b00000, 0b00000, 0b11111, 0b00010, 0b00100, 0b01000, 0b11111,
        ],
        _ => [0; 7],
    }
}

/// Draws `text` with its top-left corner at (x, y), `scale` pixels per font pixel, on a dark
/// box so that it reads on any background.
pub fn draw_text(img: &mut RgbImage, at: (i64, i64), text: &str, scale: usize, color: Rgb) {
    let scale = scale.max(1) as i64;
    let (x0, y0) = at;
    let n = text.chars().count() as i64;
    for y in y0 - scale..y0 + 8 * scale {
        for x in x0 - scale..x0 + n * 6 * scale + scale {
            plot(img, x, y, [0, 0, 0]);
        }
    }
    for (k, c) in text.chars().enumerate() {
        let rows = glyph(c);
        for (r, bits) in rows.iter().enumerate() {
            for col in 0..5 {
                if bits & (1 << (4 - col)) != 0 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            plot(
                                img,
                                x0 + (k as i64 * 6 + col) * scale + dx,
                                y0 + r as i64 * scale + dy,
                                color,
                            );
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_reach_both_ends_and_clip() {
        let mut img = RgbImage::filled(10, 10, [0, 0, 0]);
        draw_line(&mut img, (1.0, 1.0), (8.0, 5.0), [255, 0, 0]);
        assert_eq!(img.get(1, 1), Some([255, 0, 0]));
        assert_eq!(img.get(8, 5), Some([255, 0, 0]));
        let lit = img.as_slice().iter().filter(|p| p[0] == 255).count();
        assert_eq!(lit, 8, "one pixel per column of a shallow line");
        // Far outside and non-finite: nothing drawn, no panic.
        draw_line(&mut img, (-50.0, -50.0), (-20.0, 300.0), [0, 255, 0]);
        draw_line(&mut img, (f64::NAN, 0.0), (3.0, 3.0), [0, 255, 0]);
        assert!(img.as_slice().iter().all(|p| p[1] == 0));
        draw_circle(&mut img, (5.0, 5.0), 3.0, [0, 0, 255]);
        assert_eq!(img.get(8, 5), Some([0, 0, 255]));
    }

    #[test]
    fn text_draws_known_glyphs_on_a_box() {
        let mut img = RgbImage::filled(60, 20, [200, 200, 200]);
        draw_text(&mut img, (2, 2), "Hi 1", 1, [255, 255, 0]);
        let lit = img
            .as_slice()
            .iter()
            .filter(|p| **p == [255, 255, 0])
            .count();
        // h: 16 pixels, i: 7, '1': 10; the space is blank.
        assert_eq!(lit, 16 + 7 + 10);
        assert_eq!(img.get(1, 1), Some([0, 0, 0]));
        draw_text(&mut img, (-100, -100), "off image ~", 3, [1, 2, 3]);
    }
}
