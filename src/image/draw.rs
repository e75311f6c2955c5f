//! Drawing on RGB images for diagnostic plots: lines, crosses and circles, clipped at the border.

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
}
