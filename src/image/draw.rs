//! Drawing on RGB images for overlays (`run --record`'s frames, `calibrate`'s corners, the
//! report's thumbnails): lines, crosses and circles by hand (one pixel wide, clipped at the
//! border: what an overlay needs), text through plotters in the shipped font.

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

/// The font of every drawn text, the charts' included (DejaVu Sans, Latin-1 and a few signs;
/// see `assets/fonts/LICENSE`), registered with plotters under [`FONT`].
const FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans-subset.ttf");
/// The family name the font is registered under.
pub const FONT: &str = "sans-serif";

/// Registers [`FONT`] with plotters (once; no system font is looked up).
pub fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The font is ours and known good; were it refused, text would be missing, no crash.
        let _ =
            plotters::style::register_font(FONT, plotters::style::FontStyle::Normal, FONT_BYTES);
    });
}

/// Draws `text` (`height` pixels tall) with its top-left corner at `at`, on a dark box so
/// that it reads on any background; clipped at the border.
pub fn draw_text(img: &mut RgbImage, at: (i64, i64), text: &str, height: u32, color: Rgb) {
    use plotters::prelude::*;
    register_font();
    let (w, h) = (img.width(), img.height());
    let (Ok(w32), Ok(h32)) = (u32::try_from(w), u32::try_from(h)) else {
        return;
    };
    if w == 0 || h == 0 || text.is_empty() {
        return;
    }
    let at = (
        at.0.clamp(-(1 << 20), 1 << 20) as i32,
        at.1.clamp(-(1 << 20), 1 << 20) as i32,
    );
    let root = BitMapBackend::with_buffer(img.as_mut_slice().as_flattened_mut(), (w32, h32))
        .into_drawing_area();
    let colour = RGBColor(color[0], color[1], color[2]);
    let style = TextStyle::from((FONT, height.max(6) as f64).into_font()).color(&colour);
    let (tw, th) = root.estimate_text_size(text, &style).unwrap_or((0, 0));
    let pad = (height / 6).max(1) as i32;
    // Drawing into memory cannot fail but for the font; a failure leaves the image as it was.
    let _ = root.draw(&Rectangle::new(
        [
            (at.0 - pad, at.1 - pad),
            (at.0 + tw as i32 + pad, at.1 + th as i32 + pad),
        ],
        BLACK.filled(),
    ));
    let _ = root.draw(&Text::new(text, at, style));
    let _ = root.present();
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
    fn text_draws_on_a_dark_box_and_clips() {
        let mut img = RgbImage::filled(80, 24, [200, 200, 200]);
        draw_text(&mut img, (4, 4), "Hi 1.5 m", 12, [255, 255, 0]);
        let yellowish = |p: &Rgb| p[0] > 150 && p[1] > 150 && p[2] < 100;
        let lit = img.as_slice().iter().filter(|p| yellowish(p)).count();
        assert!(lit > 20, "glyphs drawn: {lit}");
        assert_eq!(img.get(2, 2), Some([0, 0, 0]), "the box behind the text");
        assert_eq!(
            img.get(79, 23),
            Some([200, 200, 200]),
            "nothing beyond the box"
        );
        draw_text(&mut img, (-100, -100), "off image ~", 36, [1, 2, 3]);
        draw_text(&mut img, (i64::MAX, i64::MIN), "far", 12, [1, 2, 3]);
        draw_text(
            &mut RgbImage::filled(0, 0, [0, 0, 0]),
            (0, 0),
            "none",
            12,
            [1, 2, 3],
        );
    }
}
