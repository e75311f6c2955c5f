//! The `sectors` marker (paper 001, issue 25): fan-shaped black and white areas in three
//! zones about the centre, read by adaptive template matching and the profile checker.
//!
//! In progress: this part is the marker's geometry ([`SectorLayout`]: its print, its SVG),
//! the profile checker ([`profile`]), the correlation-coefficient matching ([`atm`]) and the
//! search with no altitude known ([`search`]: where the fan edges meet, then circles read over
//! radii), each tested on its own; the family behind [`super::MarkerFamily`] (tracking by
//! ATM, keypoints, pose, the night path) comes next.
//!
//! # The geometry (units of the side S; marker frame X right, Y up, the print's face +Z)
//!
//! Paper 001 (section 3.2.1, Figure 2): a 1 m × 1 m square holding three circles, the area
//! between them evenly divided into 8 fan-shaped areas with black and white evenly distributed;
//! about the centre 7 white fans and one black (the direction); a circle about the centre (the
//! profile) crosses 14 sub-profiles, 7 black of similar width and 7 white of which one (P2–P3)
//! is wider; its keypoints P2, P4, P9, P13 lie at (±0.175, ±0.35) m (Table 6). Our choice:
//!
//! - **Zone 0**, radius < [`R1`] = 0.15: 8 fans of 45° centred on 0°, 45°, …; the fan centred on
//!   +X (−22.5° to 22.5°) black, the other 7 white.
//! - **Zone 1**, [`R1`] to [`R2`] = 0.30: the same 8 fans, alternately white (the one on +X)
//!   and black: a black fan always between two white ones.
//! - **Zone 2**, [`R2`] to [`R3`] = 0.48, the profile's zone: the 8 fans whose edges run to the
//!   square's corners and the middles of its sides, each halved, black and white, by the ray
//!   to the middle of its stretch of the square's edge (the 16 rays meet the square's perimeter
//!   every S/4: slices of 26.6° and 18.4°); the 16 slices alternate black and white
//!   but for one black slice left white ([`WIDE_SLICE`]), which with its two white neighbours
//!   makes the wide white sub-profile. A circle in zone 2 crosses 14 sub-profiles: 7 black
//!   (18.4° and 26.6° wide in turn) and 7 white, one of them 71.6° wide, from 333.4° to 45°.
//! - Outside [`R3`], white to the square's edge.
//!
//! The four points of Table 6 are where the rays to (±0.25, ±0.5)·S cross the profile circle
//! of radius [`PROFILE_RADIUS`] = 0.7·|(0.25, 0.5)| ≈ 0.391: (±0.175, ±0.35) for S = 1 m. They
//! are the sub-profile boundaries at 63.4°, 116.6°, 243.4° and 296.6°. The paper's labels for
//! them (P2, P4, P9, P13) cannot all be boundaries of one 14-sub-profile circle numbered in
//! turn with blacks of similar width (their spacing, 2, 5, 4 and 3 sub-profiles over 53° and
//! 127° alternately, needs whites of negative width), so we keep the text's numbering: the
//! boundaries counter-clockwise with the wide white sub-profile from P2 (333.4°) to P3 (45°),
//! which puts Table 6's points at P4, P6, P12 and P14 (see [`SectorLayout::boundary_deg`]).

pub mod atm;
pub mod profile;
pub mod search;

use std::f64::consts::TAU;

use crate::image::GrayImage;

/// Outer radius of zone 0 (the direction's black fan), units of S.
pub const R1: f64 = 0.15;
/// Outer radius of zone 1 (8 fans alternately white and black), units of S.
pub const R2: f64 = 0.30;
/// Outer radius of zone 2 (the profile's 16 slices), units of S.
pub const R3: f64 = 0.48;
/// The profile circle through Table 6's keypoints: 0.7 of the way to (0.25, 0.5), units of S.
pub const PROFILE_RADIUS: f64 = 0.391_311_896_062_463_2;
/// Zone 2's slice left white (slice k runs from ray k to ray k + 1, counter-clockwise; ray 0 on
/// +X): with slices 15 and 1 it makes the wide white sub-profile.
pub const WIDE_SLICE: usize = 0;
/// Sub-profiles a circle in zone 2 crosses.
pub const SUB_PROFILES: usize = 14;

/// The angle of zone 2's ray `k` (0..16), radians in [0, 2π): toward the point of the square's
/// perimeter S/4·k along it counter-clockwise from the middle of the right side.
pub fn ray_angle(k: usize) -> f64 {
    // The perimeter points, units of S, from (0.5, 0) counter-clockwise every 0.25.
    const P: [(f64, f64); 16] = [
        (0.5, 0.0),
        (0.5, 0.25),
        (0.5, 0.5),
        (0.25, 0.5),
        (0.0, 0.5),
        (-0.25, 0.5),
        (-0.5, 0.5),
        (-0.5, 0.25),
        (-0.5, 0.0),
        (-0.5, -0.25),
        (-0.5, -0.5),
        (-0.25, -0.5),
        (0.0, -0.5),
        (0.25, -0.5),
        (0.5, -0.5),
        (0.5, -0.25),
    ];
    let (x, y) = P[k % 16];
    y.atan2(x).rem_euclid(TAU)
}

/// The `sectors` marker of side S.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectorLayout {
    /// Side of the square, metres.
    pub side_m: f64,
}

impl SectorLayout {
    /// Whether the print is white at (`x`, `y`), metres in the marker frame.
    pub fn is_white(&self, x: f64, y: f64) -> bool {
        let (u, v) = (x / self.side_m, y / self.side_m);
        if u.abs() > 0.5 || v.abs() > 0.5 {
            return true;
        }
        let r = u.hypot(v);
        let a = v.atan2(u).rem_euclid(TAU);
        // The fan of zones 0 and 1: k = round(a / 45°), the one on +X is 0.
        let fan = ((a / (TAU / 8.0)).round() as usize) % 8;
        if r < R1 {
            fan != 0
        } else if r < R2 {
            fan.is_multiple_of(2)
        } else if r < R3 {
            let slice = zone2_slice(a);
            slice % 2 == 1 || slice == WIDE_SLICE
        } else {
            true
        }
    }

    /// The print as a `px`×`px` gray image (the texel convention of
    /// [`super::MarkerFamily::texture`]: texel (c, r) covers X = (c + 0.5)/N·S − S/2,
    /// Y = S/2 − (r + 0.5)/N·S), its edges anti-aliased.
    pub fn texture(&self, px: usize) -> GrayImage {
        super::render_print(px, self.side_m, |x, y| self.is_white(x, y))
    }

    /// The print as an SVG document, millimetres (y down: marker Y = +S/2 is the top).
    pub fn svg(&self) -> String {
        let s = self.side_m * 1000.0;
        let c = s / 2.0;
        let mut out = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{s}mm\" height=\"{s}mm\" \
             viewBox=\"0 0 {s} {s}\">\n<rect x=\"0\" y=\"0\" width=\"{s}\" height=\"{s}\" \
             fill=\"#fff\"/>\n"
        );
        // An annular sector from a0 to a1 (radians, counter-clockwise in the marker frame)
        // between radii r0 and r1 (mm): y is flipped, so the arcs sweep clockwise on the page.
        let sector = |out: &mut String, a0: f64, a1: f64, r0: f64, r1: f64| {
            let p = |r: f64, a: f64| (c + r * a.cos(), c - r * a.sin());
            let large = u8::from(a1 - a0 > std::f64::consts::PI);
            let (x0, y0) = p(r1, a0);
            let (x1, y1) = p(r1, a1);
            let (x2, y2) = p(r0, a1);
            let (x3, y3) = p(r0, a0);
            if r0 > 0.0 {
                out.push_str(&format!(
                    "<path d=\"M {x0:.4} {y0:.4} A {r1:.4} {r1:.4} 0 {large} 0 {x1:.4} {y1:.4} \
                     L {x2:.4} {y2:.4} A {r0:.4} {r0:.4} 0 {large} 1 {x3:.4} {y3:.4} Z\" \
                     fill=\"#000\"/>\n"
                ));
            } else {
                out.push_str(&format!(
                    "<path d=\"M {c:.4} {c:.4} L {x0:.4} {y0:.4} A {r1:.4} {r1:.4} 0 {large} 0 \
                     {x1:.4} {y1:.4} Z\" fill=\"#000\"/>\n"
                ));
            }
        };
        let eighth = TAU / 8.0;
        // Zone 0: the fan on +X.
        sector(&mut out, -eighth / 2.0, eighth / 2.0, 0.0, R1 * s);
        // Zone 1: the odd fans.
        for k in (1..8).step_by(2) {
            let mid = k as f64 * eighth;
            sector(
                &mut out,
                mid - eighth / 2.0,
                mid + eighth / 2.0,
                R1 * s,
                R2 * s,
            );
        }
        // Zone 2: the even slices but the wide one.
        for k in (0..16).step_by(2).filter(|&k| k != WIDE_SLICE) {
            let (a0, a1) = (ray_angle(k), ray_angle(k + 1));
            let a1 = if a1 <= a0 { a1 + TAU } else { a1 };
            sector(&mut out, a0, a1, R2 * s, R3 * s);
        }
        out.push_str("</svg>\n");
        out
    }

    /// The counter-clockwise angle of boundary Pₙ (`n` in 1..=14, see the module docs) on a
    /// circle in zone 2, degrees in [0, 360): the wide white sub-profile runs from P2 to P3.
    pub fn boundary_deg(n: usize) -> f64 {
        // The wide white spans slices 15, 0 and 1 (rays 0 and 1 lie inside it): P2 is ray 15,
        // P3 ray 2, and on from there; P1 is ray 14.
        let ray = match n.clamp(1, SUB_PROFILES) {
            1 => 14,
            2 => 15,
            n => n - 1,
        };
        ray_angle(ray).to_degrees()
    }

    /// Where boundary Pₙ crosses the profile circle ([`PROFILE_RADIUS`]), metres.
    pub fn profile_point_m(&self, n: usize) -> (f64, f64) {
        let a = Self::boundary_deg(n).to_radians();
        let r = PROFILE_RADIUS * self.side_m;
        (r * a.cos(), r * a.sin())
    }
}

/// Zone 2's slice holding the angle `a` (radians in [0, 2π)).
fn zone2_slice(a: f64) -> usize {
    (0..16)
        .find(|&k| {
            let (a0, a1) = (ray_angle(k), ray_angle(k + 1));
            if a1 > a0 {
                a >= a0 && a < a1
            } else {
                a >= a0 || a < a1
            }
        })
        .unwrap_or(0)
}

#[cfg(test)]
mod tests;
