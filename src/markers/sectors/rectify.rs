//! The marker seen square-on (beyond paper 001): under a steep tilt the circles about the
//! image of the centre leave zone 2 (an ellipse as narrow as cos 50° ≈ 0.64 of its length has
//! no circle within R2…R3), so a tracked frame is first resampled into the marker's plane
//! through the last pose, where zone 2 is round again; the profile checker and the keypoints
//! work there, and the keypoints are mapped back into the frame.
//!
//! The mapping goes through a grid of [`GRID`]² cells whose nodes are the last pose's exact
//! projections (lens distortion included), bilinear inside a cell: the keypoints found in the
//! resampled patch are mapped back through the same grid, so an error of the last pose moves
//! where the patch looks, not where a point found in it lands (but for the grid's own
//! interpolation, a small fraction of a pixel over a cell).

use nalgebra::{Vector2, Vector3};

use crate::geometry::{Camera, MarkerToCamera};
use crate::image::{sample_bilinear, GrayImage, ImageView};

/// Cells of the mapping grid per side.
pub const GRID: usize = 16;

/// The patch covers this much of the marker's side (the print and a little ground).
pub const SPAN: f64 = 1.04;

/// The marker's plane resampled square-on.
#[derive(Clone, Debug, Default)]
pub struct Rectifier {
    n: usize,
    nodes: Vec<Vector2<f64>>,
    /// The resampled patch, `n`×`n`: pixel (c, r) at marker ((c / (n − 1) − ½)·SPAN·S,
    /// (½ − r / (n − 1))·SPAN·S).
    pub image: GrayImage,
    /// Per pixel of `image`, 255 where it comes from inside the frame, 0 where from outside
    /// (only a patch built with `outside_ok` has any).
    pub valid: GrayImage,
}

impl Rectifier {
    /// Sets up an `n`×`n` patch of the marker of side `side_m` at `pose` through `camera`;
    /// false when a node does not project, or falls outside the frame unless `outside_ok`
    /// (the patch then marks what it could not see, [`Self::valid`]).
    pub fn build(
        &mut self,
        camera: &Camera,
        pose: &MarkerToCamera,
        side_m: f64,
        n: usize,
        outside_ok: bool,
    ) -> bool {
        self.n = n.max(2);
        self.nodes.clear();
        self.nodes.reserve((GRID + 1) * (GRID + 1));
        let span = SPAN * side_m;
        let (w, h) = (camera.width() as f64, camera.height() as f64);
        for j in 0..=GRID {
            for i in 0..=GRID {
                let (x, y) = (
                    (i as f64 / GRID as f64 - 0.5) * span,
                    (0.5 - j as f64 / GRID as f64) * span,
                );
                let Some(p) = camera.project(&pose.apply(&Vector3::new(x, y, 0.0))) else {
                    return false;
                };
                let inside = p.x >= 0.0 && p.y >= 0.0 && p.x <= w - 1.0 && p.y <= h - 1.0;
                if !(inside || outside_ok) {
                    return false;
                }
                self.nodes.push(p);
            }
        }
        true
    }

    /// The patch's side, pixels.
    pub fn side(&self) -> usize {
        self.n
    }

    /// Where the patch's point `p` (pixels) lies in the frame.
    pub fn to_frame(&self, p: Vector2<f64>) -> Vector2<f64> {
        let scale = GRID as f64 / (self.n - 1) as f64;
        let (gu, gv) = (
            (p.x * scale).clamp(0.0, GRID as f64),
            (p.y * scale).clamp(0.0, GRID as f64),
        );
        let (i, j) = ((gu as usize).min(GRID - 1), (gv as usize).min(GRID - 1));
        let (fu, fv) = (gu - i as f64, gv - j as f64);
        let at = |i: usize, j: usize| self.nodes[j * (GRID + 1) + i];
        (at(i, j) * (1.0 - fu) + at(i + 1, j) * fu) * (1.0 - fv)
            + (at(i, j + 1) * (1.0 - fu) + at(i + 1, j + 1) * fu) * fv
    }

    /// Resamples `frame` (of the camera's size) into [`Self::image`].
    pub fn warp(&mut self, frame: &ImageView<'_, u8>) {
        let n = self.n;
        self.image.resize(n, n);
        self.valid.resize(n, n);
        let (w, h) = (frame.width() as f64, frame.height() as f64);
        for r in 0..n {
            for c in 0..n {
                let p = self.to_frame(Vector2::new(c as f64, r as f64));
                let inside = p.x >= 0.0 && p.y >= 0.0 && p.x <= w - 1.0 && p.y <= h - 1.0;
                self.image.row_mut(r)[c] = sample_bilinear(frame, p.x, p.y).round() as u8;
                self.valid.row_mut(r)[c] = if inside { 255 } else { 0 };
            }
        }
    }
}
