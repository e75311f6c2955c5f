//! Sub-pixel refinement of X-corners (the saddle points of a chessboard).
//!
//! At the true corner q every image gradient g(p) in a window is orthogonal to p − q: on the flat
//! parts of the squares g = 0, on their edges p − q runs along the edge. Minimising
//! Σ w(p) (g(p)ᵀ(p − q))² gives q = (Σ w g gᵀ)⁻¹ Σ w g gᵀ p (Förstner & Gülch 1987; what
//! OpenCV's `cornerSubPix` iterates). The window's weights are re-centred on each new estimate;
//! the gradients are the pixels' own central differences, so no interpolation biases them.

use nalgebra::{Matrix2, Vector2};

use crate::image::ImageView;

/// Largest [`SubpixParams::half_window`]; larger values are clamped to it.
pub const MAX_HALF_WINDOW: usize = 32;

/// Parameters of [`refine_corner`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubpixParams {
    /// Half side of the square window in pixels (the window is 2·half + 1 samples wide).
    pub half_window: usize,
    /// Most iterations.
    pub max_iterations: usize,
    /// Stop when an iteration moves the estimate by less than this (pixels).
    pub epsilon_px: f64,
}

impl Default for SubpixParams {
    fn default() -> Self {
        Self {
            half_window: 5,
            max_iterations: 40,
            epsilon_px: 1e-3,
        }
    }
}

/// Refines a corner estimate `start`. `None` when the window has no gradient structure (a flat
/// or one-edge window, whose normal matrix is singular) or the estimate leaves the window it
/// started in — a sign that no corner lies there.
pub fn refine_corner(
    view: &ImageView<'_, u8>,
    start: Vector2<f64>,
    params: &SubpixParams,
) -> Option<Vector2<f64>> {
    let half = params.half_window.clamp(1, MAX_HALF_WINDOW) as i64;
    let (w, h) = (view.width() as i64, view.height() as i64);
    let inv_half = 1.0 / half as f64;
    let mut q = start;
    for _ in 0..params.max_iterations {
        if !(q.x.is_finite() && q.y.is_finite()) {
            return None;
        }
        // Pixels of the window around q, central-difference gradients from the pixels
        // themselves (no interpolation), Gaussian weights centred on q (e⁻¹ per axis at
        // the window's edge, as cornerSubPix weights).
        let (qc, qr) = (q.x.round() as i64, q.y.round() as i64);
        let (c0, c1) = ((qc - half).max(1), (qc + half).min(w - 2));
        if c0 > c1 {
            return None;
        }
        let mut wx = [0.0f64; 2 * MAX_HALF_WINDOW + 1];
        for (k, c) in (c0..=c1).enumerate() {
            let x = (c as f64 - q.x) * inv_half;
            wx[k] = (-x * x).exp();
        }
        let mut a = Matrix2::zeros();
        let mut b = Vector2::zeros();
        for r in (qr - half).max(1)..=(qr + half).min(h - 2) {
            let wy = (r as f64 - q.y) * inv_half;
            let wy = (-wy * wy).exp();
            let (up, mid, down) = (
                view.row(r as usize - 1),
                view.row(r as usize),
                view.row(r as usize + 1),
            );
            for (k, c) in (c0..=c1).enumerate() {
                let cu = c as usize;
                let gx = 0.5 * (mid[cu + 1] as f64 - mid[cu - 1] as f64);
                let gy = 0.5 * (down[cu] as f64 - up[cu] as f64);
                let wgt = wy * wx[k];
                let (gxx, gxy, gyy) = (wgt * gx * gx, wgt * gx * gy, wgt * gy * gy);
                let (px, py) = (c as f64, r as f64);
                a[(0, 0)] += gxx;
                a[(0, 1)] += gxy;
                a[(1, 1)] += gyy;
                b.x += gxx * px + gxy * py;
                b.y += gxy * px + gyy * py;
            }
        }
        a[(1, 0)] = a[(0, 1)];
        let det = a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(0, 1)];
        let trace = a[(0, 0)] + a[(1, 1)];
        // Both eigenvalues well away from zero: two edge directions in the window.
        if !(det > 1e-4 * trace * trace) {
            return None;
        }
        let next = a.try_inverse()? * b;
        let step = (next - q).norm();
        q = next;
        if (q - start).norm() > half as f64 + 0.5 {
            return None;
        }
        if step < params.epsilon_px {
            break;
        }
    }
    Some(q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GrayImage;

    /// A chessboard corner at (cu, cv), rotated by `angle`, area-sampled 8×8 per pixel.
    fn x_corner(cu: f64, cv: f64, angle: f64) -> GrayImage {
        let (s, c) = angle.sin_cos();
        GrayImage::from_fn(40, 40, |col, row| {
            let mut acc = 0.0;
            for sy in 0..8 {
                for sx in 0..8 {
                    let x = col as f64 - 0.5 + (sx as f64 + 0.5) / 8.0 - cu;
                    let y = row as f64 - 0.5 + (sy as f64 + 0.5) / 8.0 - cv;
                    let (xr, yr) = (c * x + s * y, -s * x + c * y);
                    acc += if (xr > 0.0) == (yr > 0.0) { 1.0 } else { 0.0 };
                }
            }
            let t = acc / 64.0;
            let (lo, hi) = (20.0f64, 235.0f64);
            (lo + (hi - lo) * t).round() as u8
        })
    }

    #[test]
    fn finds_a_synthetic_corner_to_a_few_hundredths_of_a_pixel() {
        for &(cu, cv, angle) in &[(19.3, 20.7, 0.0), (20.45, 18.9, 0.4), (18.8, 19.15, 1.1)] {
            let img = x_corner(cu, cv, angle);
            let start = Vector2::new(cu.round() + 1.0, cv.round() - 1.0);
            let q =
                refine_corner(&img.view(), start, &SubpixParams::default()).expect("corner found");
            let err = (q - Vector2::new(cu, cv)).norm();
            assert!(err < 0.04, "({cu}, {cv}, {angle}): error {err} px");
        }
    }

    #[test]
    fn a_flat_window_has_no_corner() {
        let img = GrayImage::filled(30, 30, 128);
        let q = refine_corner(
            &img.view(),
            Vector2::new(15.0, 15.0),
            &SubpixParams::default(),
        );
        assert!(q.is_none());
    }

    #[test]
    fn a_single_edge_has_no_corner() {
        let img = GrayImage::from_fn(30, 30, |c, _| if c < 15 { 30 } else { 220 });
        let q = refine_corner(
            &img.view(),
            Vector2::new(15.0, 12.0),
            &SubpixParams::default(),
        );
        assert!(q.is_none());
    }
}
