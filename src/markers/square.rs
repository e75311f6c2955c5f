//! The `square` family: a black square on a white margin with one white orientation square.
//!
//! Geometry (side S, see [`SquareMarker`]): the black square spans |X|, |Y| ≤ h with
//! h = [`BLACK_HALF_RATIO`]·S, so the white margin is (½ − [`BLACK_HALF_RATIO`])·S wide on each
//! side. Inside the black square, a white square of half-side [`DOT_HALF_RATIO`]·h centred at
//! (−h/2, +h/2) (the top-left quadrant) breaks the four-fold symmetry, so the yaw is unambiguous.
//! The keypoints are the black square's corners: top-left, top-right, bottom-right, bottom-left.
//! This is the outline an ArUco or AprilTag detector uses, so pose accuracy can be compared with
//! theirs on the same scenes.
//!
//! Detection:
//! 1. candidates — adaptive mean threshold (dark = below the local mean by an offset), outer
//!    borders (Suzuki–Abe), Douglas–Peucker, convex quadrilaterals away from the image border;
//! 2. identify — sample the candidate through the homography of the unit square: the interior must
//!    be dark, the margin bright, and exactly one quadrant (the orientation square) bright;
//! 3. keypoints — sub-pixel edges: along each side, the gradient peak across the edge
//!    (parabolic interpolation); the edge points are undistorted and each side is fitted as a
//!    straight line in normalised coordinates (total least squares with one outlier pass), so the
//!    corners are right even under strong lens distortion; corners are the lines' intersections.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::{check_positive, render_print, Identified, Input, MarkerError, MarkerFamily, Scratch};
use crate::geometry::Camera;
use crate::image::{sample_bilinear, GrayImage};
use crate::imgproc::edges::{fit_straight_edge, linear_light_table, polygon_corners};
use crate::imgproc::polygon::{approx_polygon_closed, normalize_quad};
use crate::imgproc::threshold::{adaptive_threshold_mean, AdaptiveThresholdParams};
use crate::pose::homography::{fit_homography, map_point};
use crate::pose::Correspondence;

/// Half-side of the black square as a fraction of the marker side.
pub const BLACK_HALF_RATIO: f64 = 0.375;
/// Half-side of the orientation square as a fraction of the black half-side.
pub const DOT_HALF_RATIO: f64 = 0.25;

/// Square corners in units of the black half-side: TL, TR, BR, BL.
const UNIT_CORNERS: [(f64, f64); 4] = [(-1.0, 1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)];
/// Points inside the black square, clear of the orientation square (units of h).
const DARK_SAMPLES: [(f64, f64); 9] = [
    (0.0, 0.0),
    (0.12, 0.0),
    (-0.12, 0.0),
    (0.0, 0.12),
    (0.0, -0.12),
    (0.82, 0.0),
    (-0.82, 0.0),
    (0.0, 0.82),
    (0.0, -0.82),
];
/// Distance of the margin samples from the centre, units of h (the margin ends at 1/(2·0.375)).
const MARGIN_SAMPLE: f64 = 1.16;
/// Quadrant centres; the orientation square sits at the first in marker coordinates.
const QUADRANTS: [(f64, f64); 4] = [(-0.5, 0.5), (0.5, 0.5), (0.5, -0.5), (-0.5, -0.5)];

/// Directions round the orientation square's centre at which its shape is checked: its
/// sides' middles and its corners (units of the offsets below).
const ORIENTATION_RING: [(f64, f64); 8] = [
    (1.0, 0.0),
    (-1.0, 0.0),
    (0.0, 1.0),
    (0.0, -1.0),
    (1.0, 1.0),
    (-1.0, 1.0),
    (1.0, -1.0),
    (-1.0, -1.0),
];
/// Inside the orientation square (half-side [`DOT_HALF_RATIO`] = 0.25 of h): 0.17 h from its
/// centre (0.24 along a diagonal)...
const ORIENTATION_IN: f64 = 0.17;
/// ... and outside it, in the black square: 0.4 h from its centre (0.15 h beyond its sides; the
/// black square's edge is 0.5 h away).
const ORIENTATION_OUT: f64 = 0.4;
/// Samples of each ring that may read wrong (blur, noise).
const ORIENTATION_MISSES: usize = 2;
/// The orientation square's centre may be brighter than the margin's mean by at most this
/// share of the marker's contrast (both are the paper).
const ORIENTATION_MAX_OVER_MARGIN: f64 = 0.3;

/// Detection parameters of the `square` family.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SquareParams {
    /// Adaptive-threshold window as a fraction of the image's longer side (default 1/12; raise
    /// it when the marker fills most of the frame and its inside breaks up).
    pub threshold_window_ratio: f64,
    /// Gray levels below the local mean for a pixel to count as dark (default 6; lower it for
    /// dark, low-contrast frames).
    pub threshold_offset: f64,
    /// Shortest side of a candidate in pixels (default 10).
    pub min_side_px: f64,
    /// Least brightness difference between margin and interior, gray levels (default 20).
    pub min_contrast: f64,
    /// Douglas–Peucker tolerance as a fraction of the contour length (default 0.03).
    pub polygon_epsilon_ratio: f64,
    /// Gamma of the camera's output, undone before edges are located (default 2.2, the sRGB-like
    /// encoding of most cameras; 1.0 for linear raw data). A gamma-encoded edge is lopsided,
    /// and its gradient peak sits a fraction of a pixel inside the dark side.
    pub edge_gamma: f64,
}

impl Default for SquareParams {
    fn default() -> Self {
        Self {
            threshold_window_ratio: 1.0 / 12.0,
            threshold_offset: 6.0,
            min_side_px: 10.0,
            min_contrast: 20.0,
            polygon_epsilon_ratio: 0.03,
            edge_gamma: 2.2,
        }
    }
}

/// The `square` marker of a given side.
#[derive(Clone, Debug)]
pub struct SquareMarker {
    side_m: f64,
    params: SquareParams,
    keypoints_m: [Vector3<f64>; 4],
    /// Linear light of each 8-bit value, scaled to 0..255.
    linear: [f64; 256],
}

impl SquareMarker {
    /// A square marker of side `side_m` metres.
    pub fn new(side_m: f64, params: SquareParams) -> Result<Self, MarkerError> {
        check_positive("side_m", side_m)?;
        check_positive("threshold_window_ratio", params.threshold_window_ratio)?;
        check_positive("min_side_px", params.min_side_px)?;
        check_positive("polygon_epsilon_ratio", params.polygon_epsilon_ratio)?;
        check_positive("edge_gamma", params.edge_gamma)?;
        if !(params.threshold_offset.is_finite() && params.min_contrast.is_finite()) {
            return Err(MarkerError::Invalid {
                name: "threshold_offset/min_contrast",
                value: f64::NAN,
                must: "finite",
            });
        }
        let h = BLACK_HALF_RATIO * side_m;
        let keypoints_m = UNIT_CORNERS.map(|(x, y)| Vector3::new(x * h, y * h, 0.0));
        let linear = linear_light_table(params.edge_gamma);
        Ok(Self {
            side_m,
            params,
            keypoints_m,
            linear,
        })
    }

    /// Albedo of the printed marker at marker-plane point (x, y) in units of the black half-side:
    /// true where white.
    fn is_white(x: f64, y: f64) -> bool {
        let in_black = x.abs() <= 1.0 && y.abs() <= 1.0;
        let in_dot = (x + 0.5).abs() <= DOT_HALF_RATIO && (y - 0.5).abs() <= DOT_HALF_RATIO;
        !in_black || in_dot
    }
}

/// A convex quadrilateral that may be the black square: corners in pixels, clockwise on screen
/// (identified: the marker's top-left first).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quad {
    /// Coarse corners.
    pub corners_px: [Vector2<f64>; 4],
}

impl MarkerFamily for SquareMarker {
    type Candidate = Quad;
    type Scratch = ();

    fn name(&self) -> &'static str {
        "square"
    }

    fn side_m(&self) -> f64 {
        self.side_m
    }

    fn texture(&self, px: usize) -> GrayImage {
        let h = BLACK_HALF_RATIO * self.side_m;
        render_print(px, self.side_m, |x, y| Self::is_white(x / h, y / h))
    }

    fn svg(&self) -> String {
        let s = self.side_m * 1000.0;
        let h = BLACK_HALF_RATIO * s;
        let d = DOT_HALF_RATIO * h;
        // SVG y grows downward: marker Y = +h/2 is at s/2 − h/2.
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{s}mm\" height=\"{s}mm\" viewBox=\"0 0 {s} {s}\">\n\
<rect x=\"0\" y=\"0\" width=\"{s}\" height=\"{s}\" fill=\"#fff\"/>\n\
<rect x=\"{b}\" y=\"{b}\" width=\"{w}\" height=\"{w}\" fill=\"#000\"/>\n\
<rect x=\"{dx}\" y=\"{dy}\" width=\"{dw}\" height=\"{dw}\" fill=\"#fff\"/>\n</svg>\n",
            b = s / 2.0 - h,
            w = 2.0 * h,
            dx = s / 2.0 - h / 2.0 - d,
            dy = s / 2.0 - h / 2.0 - d,
            dw = 2.0 * d,
        )
    }

    fn keypoints_m(&self) -> &[Vector3<f64>] {
        &self.keypoints_m
    }

    fn candidates(&self, input: &Input<'_>, scratch: &mut Scratch, out: &mut Vec<Quad>) {
        let frame = &input.gray;
        let (w, h) = (frame.width(), frame.height());
        if w < 8 || h < 8 {
            return;
        }
        let window = ((w.max(h) as f64 * self.params.threshold_window_ratio) as usize).max(5);
        let tp = AdaptiveThresholdParams {
            window_px: window,
            offset: self.params.threshold_offset,
        };
        adaptive_threshold_mean(frame, &tp, &mut scratch.threshold_band, &mut scratch.binary);
        scratch.contours.find(&scratch.binary.view());
        let min_len = (2.0 * self.params.min_side_px) as usize;
        for i in 0..scratch.contours.contours.len() {
            let info = scratch.contours.contours[i];
            if info.is_hole || info.end - info.start < min_len {
                continue;
            }
            let pts = scratch.contours.points_of(i);
            let touches_border = pts
                .iter()
                .any(|&(c, r)| c <= 0 || r <= 0 || c >= w as i32 - 1 || r >= h as i32 - 1);
            if touches_border {
                continue;
            }
            let eps = (self.params.polygon_epsilon_ratio * pts.len() as f64).max(1.0);
            approx_polygon_closed(pts, eps, &mut scratch.polygon_stack, &mut scratch.polygon);
            if scratch.polygon.len() != 4 {
                continue;
            }
            let mut corners = [Vector2::zeros(); 4];
            for (k, &idx) in scratch.polygon.iter().enumerate() {
                let (c, r) = pts[idx];
                corners[k] = Vector2::new(c as f64, r as f64);
            }
            if normalize_quad(&mut corners, self.params.min_side_px) {
                out.push(Quad {
                    corners_px: corners,
                });
            }
        }
    }

    fn identify(
        &self,
        input: &Input<'_>,
        _scratch: &mut Scratch,
        candidate: &Quad,
    ) -> Option<Identified<Quad>> {
        let frame = &input.gray;
        let corners_px = &candidate.corners_px;
        let unit = UNIT_CORNERS.map(|(x, y)| Vector2::new(x, y));
        let hmg = fit_homography(&unit, corners_px)?;
        let (w, h) = (frame.width() as f64, frame.height() as f64);
        let sample = |x: f64, y: f64| -> Option<f64> {
            let p = map_point(&hmg, &Vector2::new(x, y))?;
            (p.x >= 0.0 && p.y >= 0.0 && p.x <= w - 1.0 && p.y <= h - 1.0)
                .then(|| sample_bilinear(frame, p.x, p.y))
        };
        let mut dark = [0.0; DARK_SAMPLES.len()];
        for (d, &(x, y)) in dark.iter_mut().zip(&DARK_SAMPLES) {
            *d = sample(x, y)?;
        }
        let m = MARGIN_SAMPLE;
        let margin_pts = [
            (-m, -0.7),
            (-m, 0.0),
            (-m, 0.7),
            (m, -0.7),
            (m, 0.0),
            (m, 0.7),
            (-0.7, m),
            (0.0, m),
            (0.7, m),
            (-0.7, -m),
            (0.0, -m),
            (0.7, -m),
        ];
        let mut bright = [0.0; 12];
        for (b, &(x, y)) in bright.iter_mut().zip(&margin_pts) {
            *b = sample(x, y)?;
        }
        let mut quad = [0.0; 4];
        for (q, &(x, y)) in quad.iter_mut().zip(&QUADRANTS) {
            *q = sample(x, y)?;
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let dark_level = mean(&dark);
        let bright_level = mean(&bright);
        let contrast = bright_level - dark_level;
        if contrast < self.params.min_contrast {
            return None;
        }
        let mid = 0.5 * (dark_level + bright_level);
        let dark_ok = dark.iter().filter(|&&d| d < mid).count();
        let bright_ok = bright.iter().filter(|&&b| b > mid).count();
        if dark_ok + 1 < dark.len() || bright_ok + 2 < bright.len() {
            return None;
        }
        // Exactly one quadrant lit.
        let mut lit = (0..4).filter(|&k| quad[k] > mid);
        let (Some(q), None) = (lit.next(), lit.next()) else {
            return None;
        };
        // The lit quadrant must hold a square of the orientation square's size: lit round
        // its centre to most of its half-side, dark beyond its edge (a dark slab with a bright
        // logo, a lighter with its cap, seen as a square at a steep angle, has a lit spot of
        // another shape or size there).
        let (cx, cy) = QUADRANTS[q];
        let (mut lit_in, mut dark_out) = (0, 0);
        for (dx, dy) in ORIENTATION_RING {
            let inner = sample(cx + ORIENTATION_IN * dx, cy + ORIENTATION_IN * dy)?;
            let outer = sample(cx + ORIENTATION_OUT * dx, cy + ORIENTATION_OUT * dy)?;
            lit_in += usize::from(inner > mid);
            dark_out += usize::from(outer < mid);
        }
        let n = ORIENTATION_RING.len();
        if lit_in + ORIENTATION_MISSES < n || dark_out + ORIENTATION_MISSES < n {
            return None;
        }
        // It is paper like the margin: not much brighter (a lit logo or a cap on a gray
        // surround; blur only darkens the small square).
        if quad[q] > bright_level + ORIENTATION_MAX_OVER_MARGIN * contrast {
            return None;
        }
        // The lit quadrant is nearest the candidate's corner q, which is the marker's top-left.
        let ordered = [0, 1, 2, 3].map(|i| corners_px[(q + i) % 4]);
        let agreement = (dark_ok + bright_ok) as f64 / (dark.len() + bright.len()) as f64;
        Some(Identified {
            candidate: Quad {
                corners_px: ordered,
            },
            score: contrast * agreement,
        })
    }

    fn keypoints(
        &self,
        input: &Input<'_>,
        camera: &Camera,
        identified: &Identified<Quad>,
        scratch: &mut Scratch,
        out: &mut Vec<Correspondence>,
    ) -> bool {
        let frame = &input.gray;
        out.clear();
        let corners_px = identified.candidate.corners_px;
        let mut lines = [(Vector2::zeros(), 0.0); 4];
        for k in 0..4 {
            let a = corners_px[k];
            let b = corners_px[(k + 1) % 4];
            match fit_straight_edge(
                frame,
                camera,
                a,
                b,
                false,
                &self.linear,
                &mut scratch.edge_points,
            ) {
                Some(line) => lines[k] = line,
                None => return false,
            }
        }
        // Corner k lies on side k−1 (into it) and side k (out of it).
        let tolerance = |k: usize| 3.0 + 0.1 * (corners_px[(k + 1) % 4] - corners_px[k]).norm();
        polygon_corners(&lines, &corners_px, camera, tolerance, |k, px| {
            out.push(Correspondence {
                marker_m: self.keypoints_m[k],
                image_px: px,
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texture_layout_matches_the_documented_geometry() {
        let m = SquareMarker::new(1.0, SquareParams::default()).unwrap();
        let t = m.texture(64);
        // Margin is 0.125·64 = 8 texels: texel 7 white, texel 8 black on the middle row.
        assert_eq!(t.get(7, 32), Some(255));
        assert_eq!(t.get(8, 40), Some(0));
        // The orientation square is in the top-left quadrant of the black square.
        assert_eq!(t.get(20, 20), Some(255));
        assert_eq!(t.get(44, 20), Some(0));
        assert_eq!(t.get(44, 44), Some(0));
        assert_eq!(t.get(20, 44), Some(0));
        assert!(m.svg().contains("viewBox=\"0 0 1000 1000\""));
    }

    #[test]
    fn rejects_a_bad_side() {
        assert!(SquareMarker::new(0.0, SquareParams::default()).is_err());
        assert!(SquareMarker::new(f64::NAN, SquareParams::default()).is_err());
    }
}
