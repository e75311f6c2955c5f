//! Finding the marker with no altitude known (beyond paper 001, whose template's size comes from
//! the GPS altitude at the start): where its straight fan edges meet, then the profile checker
//! over radii.
//!
//! 1. [`vote_centres`]: every strong edge pixel on its edge's crest votes
//!    along its edge's line (perpendicular to its gradient) out to a reach; the marker's 16
//!    rays and zone 1's 8 fan edges all run through its centre, which gathers their votes from
//!    a dozen directions, while a straight edge elsewhere spreads its votes along itself and a
//!    chessboard's corner gathers two. The local maxima with votes from enough directions,
//!    most votes first, are the candidate centres. (On a whole quarter frame a photographed
//!    ground's edges outnumber a small marker's; the family finds its candidates by zone 1's
//!    rings, [`super::rings`], and votes only in a small full-resolution window about one
//!    whose circles do not read.)
//! 2. [`read_at`]: at a candidate, circles of growing radius are read by the profile checker;
//!    zone 2 is the run of radii whose circles read as the marker (14 sub-profiles, the wide
//!    white clear of the rest), and its middle gives the scale. The centre is then taken from
//!    the lines through opposite boundaries ([`super::profile::centre_from_diameters`]) and the
//!    circles read again about it: each boundary must sit at one angle on every circle (the
//!    fan edges are straight lines through the centre under any perspective).

use nalgebra::Vector2;

use super::profile::{
    centre_from_diameters, coarse_could_read, read, sample_circle, sub_profiles, Reading,
    SubProfile, SAMPLES,
};
use super::{R2, R3};
use crate::image::ImageView;

/// A candidate centre: where, in the frame voted on, and its votes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Peak {
    /// Its place, pixels of the frame voted on.
    pub at: Vector2<f64>,
    /// Its votes: edge pixels whose lines pass through its 5×5 neighbourhood.
    pub votes: f64,
    /// Of 16 bins of edge direction (over 180°), how many voted there: a marker's fans meet
    /// from a dozen, a chessboard's corner gathers two.
    pub directions: u32,
    /// The radius of zone 1's ring that found it ([`super::rings`]), pixels of the frame
    /// searched; 0 for a vote's peak (no scale known).
    pub ring_radius: f64,
}

/// Buffers of [`vote_centres`].
#[derive(Clone, Debug, Default)]
pub struct VoteScratch {
    grad: Vec<(f32, f32)>,
    votes: Vec<f32>,
    smooth: Vec<f32>,
    /// Per cell, the edge directions (16 bins over 180°) that voted for it; then OR-ed over
    /// 5×5.
    directions: Vec<u16>,
    spread: Vec<u16>,
}

/// Parameters of [`vote_centres`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoteParams {
    /// Least Sobel magnitude of a voting pixel (|gx| + |gy| of the 3×3 Sobel, levels).
    pub min_gradient: f32,
    /// How far along its line an edge pixel votes, each way, pixels.
    pub reach_px: usize,
    /// Peaks kept at most.
    pub max_peaks: usize,
    /// Least number of edge directions (of 16 bins) among a peak's votes.
    pub min_directions: u32,
}

impl Default for VoteParams {
    fn default() -> Self {
        Self {
            min_gradient: 120.0,
            reach_px: 48,
            max_peaks: 8,
            min_directions: 7,
        }
    }
}

/// Step 1: candidate centres in `frame` (the quarter frame), most votes first, into `out`
/// (cleared first). A peak is a local maximum of the votes (summed over 5×5) over its 5×5
/// neighbourhood, placed at the centroid of its 3×3.
pub fn vote_centres(
    frame: &ImageView<'_, u8>,
    params: &VoteParams,
    scratch: &mut VoteScratch,
    out: &mut Vec<Peak>,
) {
    out.clear();
    let (w, h) = (frame.width(), frame.height());
    if w < 8 || h < 8 {
        return;
    }
    let votes = &mut scratch.votes;
    votes.clear();
    votes.resize(w * h, 0.0);
    let directions = &mut scratch.directions;
    directions.clear();
    directions.resize(w * h, 0);
    let px = |x: usize, y: usize| f32::from(frame.row(y)[x]);
    // The Sobel gradient of every inner pixel.
    let grad = &mut scratch.grad;
    grad.clear();
    grad.resize(w * h, (0.0, 0.0));
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let gx = px(x + 1, y - 1) + 2.0 * px(x + 1, y) + px(x + 1, y + 1)
                - px(x - 1, y - 1)
                - 2.0 * px(x - 1, y)
                - px(x - 1, y + 1);
            let gy = px(x - 1, y + 1) + 2.0 * px(x, y + 1) + px(x + 1, y + 1)
                - px(x - 1, y - 1)
                - 2.0 * px(x, y - 1)
                - px(x + 1, y - 1);
            grad[y * w + x] = (gx, gy);
        }
    }
    let mag = |i: usize| grad[i].0.abs() + grad[i].1.abs();
    let reach = params.reach_px as f32;
    for y in 2..h - 2 {
        for x in 2..w - 2 {
            let i = y * w + x;
            let m = mag(i);
            if m < params.min_gradient {
                continue;
            }
            // Only the edge's crest votes: at least as strong as both neighbours across it (the
            // gradient's direction, to the nearest of the four).
            let (gx, gy) = grad[i];
            let across = if gx.abs() > 2.4 * gy.abs() {
                1
            } else if gy.abs() > 2.4 * gx.abs() {
                w
            } else if (gx > 0.0) == (gy > 0.0) {
                w + 1
            } else {
                w - 1
            };
            if m < mag(i - across) || m < mag(i + across) {
                continue;
            }
            // Along the edge: perpendicular to the gradient; both ways, from 2 px out to the
            // reach or the frame's edge, in 16.16 fixed point.
            let norm = (gx * gx + gy * gy).sqrt();
            let (dx, dy) = (-gy / norm, gx / norm);
            let bin =
                ((dy.atan2(dx).rem_euclid(std::f32::consts::PI) / std::f32::consts::PI * 16.0)
                    as u32)
                    .min(15);
            let bit = 1u16 << bin;
            for (dx, dy) in [(dx, dy), (-dx, -dy)] {
                let room = |p: f32, d: f32, n: usize| {
                    if d > 1e-6 {
                        (n as f32 - 1.0 - p) / d
                    } else if d < -1e-6 {
                        p / -d
                    } else {
                        f32::MAX
                    }
                };
                let t_max = reach.min(room(x as f32, dx, w)).min(room(y as f32, dy, h));
                if t_max < 2.0 {
                    continue;
                }
                let (sx, sy) = ((dx * 65536.0) as i64, (dy * 65536.0) as i64);
                let (mut fx, mut fy) = (
                    ((x as i64) << 16) + 2 * sx + 32768,
                    ((y as i64) << 16) + 2 * sy + 32768,
                );
                for _ in 2..=t_max as usize {
                    let cell = (fy >> 16) as usize * w + (fx >> 16) as usize;
                    votes[cell] += 1.0;
                    directions[cell] |= bit;
                    fx += sx;
                    fy += sy;
                }
            }
        }
    }
    // The votes summed over 5×5 (separably): a line's direction from a 3×3 gradient is a few
    // degrees off, so its votes land a pixel or two beside the centre 30 pixels away.
    let smooth = &mut scratch.smooth;
    smooth.clear();
    smooth.resize(w * h, 0.0);
    for y in 0..h {
        let row = &votes[y * w..][..w];
        let mut acc: f32 = row[..2.min(w)].iter().sum();
        for x in 0..w {
            if x + 2 < w {
                acc += row[x + 2];
            }
            smooth[y * w + x] = acc;
            if x >= 2 {
                acc -= row[x - 2];
            }
        }
    }
    votes.copy_from_slice(smooth);
    for x in 0..w {
        let mut acc: f32 = (0..2.min(h)).map(|y| votes[y * w + x]).sum();
        for y in 0..h {
            if y + 2 < h {
                acc += votes[(y + 2) * w + x];
            }
            smooth[y * w + x] = acc;
            if y >= 2 {
                acc -= votes[(y - 2) * w + x];
            }
        }
    }
    let votes = &*smooth;
    // The directions OR-ed over the same 5×5.
    let spread = &mut scratch.spread;
    spread.clear();
    spread.resize(w * h, 0);
    for y in 0..h {
        for x in 0..w {
            let (a, b) = (x.saturating_sub(2), (x + 2).min(w - 1));
            spread[y * w + x] = directions[y * w + a..=y * w + b]
                .iter()
                .fold(0, |m, d| m | d);
        }
    }
    directions.copy_from_slice(spread);
    for y in 0..h {
        for x in 0..w {
            let (a, b) = (y.saturating_sub(2), (y + 2).min(h - 1));
            spread[y * w + x] = (a..=b).fold(0, |m, yy| m | directions[yy * w + x]);
        }
    }
    for y in 2..h - 2 {
        for x in 2..w - 2 {
            let v = votes[y * w + x];
            if v <= 0.0 {
                continue;
            }
            let n_directions = spread[y * w + x].count_ones();
            if !is_local_max(votes, w, x, y) || n_directions < params.min_directions {
                continue;
            }
            let (mut sx, mut sy, mut s) = (0.0f64, 0.0f64, 0.0f64);
            for ny in y - 1..=y + 1 {
                for nx in x - 1..=x + 1 {
                    let u = f64::from(votes[ny * w + nx]);
                    sx += u * nx as f64;
                    sy += u * ny as f64;
                    s += u;
                }
            }
            let peak = Peak {
                at: Vector2::new(sx / s, sy / s),
                votes: f64::from(v),
                directions: n_directions,
                ring_radius: 0.0,
            };
            insert_best(out, 0, peak, params.max_peaks);
        }
    }
}

/// Whether `map[y·w + x]` is the largest over its 5×5 neighbourhood (which must lie inside
/// the map), ties broken toward the first in raster order.
pub(super) fn is_local_max(map: &[f32], w: usize, x: usize, y: usize) -> bool {
    let v = map[y * w + x];
    (y - 2..=y + 2).all(|ny| {
        (x - 2..=x + 2).all(|nx| {
            let u = map[ny * w + nx];
            !(u > v || (u == v && (ny, nx) < (y, x)))
        })
    })
}

/// Inserts `peak` into `out[first..]`, kept most votes first and at most `max` long.
pub(super) fn insert_best(out: &mut Vec<Peak>, first: usize, peak: Peak, max: usize) {
    let k = first + out[first..].partition_point(|p| p.votes >= peak.votes);
    if k < first + max {
        out.insert(k, peak);
        out.truncate(first + max);
    }
}

/// What [`read_at`] found: the marker's centre in the frame, the radius of the circle read
/// there (in zone 2, near the profile's), the side it implies, and that circle's reading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Found {
    /// The centre, pixels.
    pub centre: Vector2<f64>,
    /// The radius read, pixels.
    pub radius: f64,
    /// The marker's side in pixels (the scale across zone 2's run of radii).
    pub side_px: f64,
    /// The reading at `radius` about `centre`.
    pub reading: Reading,
}

/// Buffers of [`read_at`].
#[derive(Clone, Debug, Default)]
pub struct ReadScratch {
    values: Vec<f64>,
    subs: Vec<SubProfile>,
}

/// Radii tried grow by this factor (zone 2 spans R3/R2 = 1.6: about eight of them).
const RADIUS_STEP: f64 = 1.06;
/// A boundary's angles about the centre on two circles of zone 2 differ by at most this,
/// degrees (the marker's rays are straight lines through it; noise moves them a fraction).
const MAX_BEND_DEG: f64 = 3.0;
/// Least contrast (max − min of a circle's values) for a reading, levels.
pub(crate) const MIN_CONTRAST: f64 = 30.0;

/// Step 2: the marker about `guess` in `frame`, read on circles from `min_radius` to
/// `max_radius` pixels; `None` when no run of at least three consecutive radii reads as the
/// marker.
pub fn read_at(
    frame: &ImageView<'_, u8>,
    guess: Vector2<f64>,
    (min_radius, max_radius): (f64, f64),
    scratch: &mut ReadScratch,
) -> Option<Found> {
    let ReadScratch { values, subs } = scratch;
    values.resize(SAMPLES, 0.0);
    let values: &mut [f64; SAMPLES] = values.as_mut_slice().try_into().ok()?;
    let mut reading_at = |centre: Vector2<f64>, r: f64| -> Option<Reading> {
        if !coarse_could_read(frame, centre, r, MIN_CONTRAST)
            || !sample_circle(frame, centre, r, values)
        {
            return None;
        }
        (sub_profiles(values, subs) >= MIN_CONTRAST)
            .then(|| read(subs))
            .flatten()
    };
    // The longest run of radii that read as the marker.
    let (mut best, mut run): ((f64, f64, usize), Option<(f64, usize)>) = ((0.0, 0.0, 0), None);
    let mut r = min_radius.max(3.0);
    while r <= max_radius {
        if reading_at(guess, r).is_some() {
            let (start, n) = run.unwrap_or((r, 0));
            run = Some((start, n + 1));
            if n + 1 > best.2 {
                best = (start, r, n + 1);
            }
        } else {
            run = None;
        }
        r *= RADIUS_STEP;
    }
    let (r0, r1, n) = best;
    if n < 3 {
        return None;
    }
    // Zone 2 runs from R2 to R3 of the side: the run's middle (geometric) is about
    // √(R2·R3)·side, and the circles read for the centre sit a third of the way in from
    // either end of the run.
    let side = (r0 * r1).sqrt() / (R2 * R3).sqrt();
    let (ra, rb) = (
        r0 * (r1 / r0).powf(1.0 / 3.0),
        r0 * (r1 / r0).powf(2.0 / 3.0),
    );
    let mut centre = guess;
    for _ in 0..3 {
        let (a, b) = (reading_at(centre, ra)?, reading_at(centre, rb)?);
        let next = centre_from_diameters(&[(a, centre, ra), (b, centre, rb)])?;
        let moved = (next - centre).norm();
        centre = next;
        if moved < 0.05 {
            break;
        }
    }
    // About the marker's centre each fan edge is a straight line through it under any
    // perspective: its boundary sits at one angle on every circle. Chance runs of fourteen
    // stripes (a circle across a chessboard and a print) do not.
    let (a, b) = (reading_at(centre, ra)?, reading_at(centre, rb)?);
    let bend = a
        .boundaries_deg
        .iter()
        .zip(&b.boundaries_deg)
        .map(|(p, q)| ((p - q + 180.0).rem_euclid(360.0) - 180.0).abs())
        .fold(0.0, f64::max);
    if bend > MAX_BEND_DEG {
        return None;
    }
    let radius = (ra * rb).sqrt();
    let reading = reading_at(centre, radius)?;
    Some(Found {
        centre,
        radius,
        side_px: side,
        reading,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::{sample_bilinear, GrayImage};
    use crate::markers::sectors::SectorLayout;

    /// A `w`×`h` frame of a textured ground with the marker's print (`px` texels) drawn at
    /// `centre`, `side` pixels wide, turned by `turn` (radians, counter-clockwise on the page),
    /// its x axis stretched by `stretch` (a tilt's foreshortening).
    fn scene(
        w: usize,
        h: usize,
        centre: (f64, f64),
        side: f64,
        turn: f64,
        stretch: f64,
    ) -> GrayImage {
        let px = 512;
        let print = SectorLayout { side_m: 1.0 }.texture(px);
        let (c, s) = (turn.cos(), turn.sin());
        GrayImage::from_fn(w, h, |x, y| {
            let (dx, dy) = (x as f64 - centre.0, y as f64 - centre.1);
            // Back into the marker's page axes (x right, y down), unstretched.
            let (u, v) = ((c * dx - s * dy) / stretch, s * dx + c * dy);
            let (tu, tv) = (
                u / side * px as f64 + px as f64 / 2.0 - 0.5,
                v / side * px as f64 + px as f64 / 2.0 - 0.5,
            );
            if tu < 0.0 || tv < 0.0 || tu > px as f64 - 1.0 || tv > px as f64 - 1.0 {
                // Ground: a gentle texture with some straight edges.
                let stripe = if (x / 23 + y / 31) % 2 == 0 { 20 } else { 0 };
                (110 + stripe + (x * 7 + y * 3) % 17) as u8
            } else {
                sample_bilinear(&print.view(), tu, tv).round() as u8
            }
        })
    }

    #[test]
    fn the_fans_meet_at_the_centre_and_the_circles_read_the_marker_there() {
        // A turned marker, 120 px wide, slightly foreshortened, in a 320×200 frame.
        for (turn_deg, stretch) in [(0.0f64, 1.0), (37.0, 0.9), (200.0, 1.0), (291.0, 0.8)] {
            let truth = (171.3, 96.8);
            let f = scene(320, 200, truth, 120.0, turn_deg.to_radians(), stretch);
            let mut peaks = Vec::new();
            vote_centres(
                &f.view(),
                &VoteParams::default(),
                &mut VoteScratch::default(),
                &mut peaks,
            );
            let t = Vector2::new(truth.0, truth.1);
            // The votes' peak within a twentieth of the side (the lines' directions from a 3×3
            // gradient scatter them); the circles' reading puts the centre right.
            let best = peaks.first().expect("a peak");
            assert!(
                (best.at - t).norm() < 6.0,
                "{turn_deg}°: peak at {} vs {t}",
                best.at
            );
            let found = read_at(
                &f.view(),
                best.at,
                (5.0, 100.0),
                &mut ReadScratch::default(),
            )
            .unwrap_or_else(|| panic!("{turn_deg}°: not read"));
            assert!(
                (found.centre - t).norm() < 0.4,
                "{turn_deg}°: {} vs {t}",
                found.centre
            );
            if stretch == 1.0 {
                assert!(
                    (found.side_px - 120.0).abs() < 12.0,
                    "{turn_deg}°: side {}",
                    found.side_px
                );
                // The wide white's bisector, 9.2° in the marker, turned on the page.
                let want = (9.217 + turn_deg).rem_euclid(360.0);
                let d = (found.reading.direction_deg - want + 180.0).rem_euclid(360.0) - 180.0;
                assert!(
                    d.abs() < 1.0,
                    "{turn_deg}°: direction {}",
                    found.reading.direction_deg
                );
            }
        }
    }

    #[test]
    fn ground_alone_reads_as_no_marker() {
        let f = GrayImage::from_fn(320, 200, |x, y| {
            // A chessboard corner, stripes and a ring: edges that meet, but no fans.
            let board = if (x / 20 + y / 20) % 2 == 0 { 40 } else { 210 };
            let r = ((x as f64 - 250.0).hypot(y as f64 - 60.0) / 8.0) as usize;
            if x < 160 {
                board
            } else if r.is_multiple_of(2) {
                60
            } else {
                200
            }
        });
        let mut peaks = Vec::new();
        vote_centres(
            &f.view(),
            &VoteParams::default(),
            &mut VoteScratch::default(),
            &mut peaks,
        );
        assert!(!peaks.is_empty());
        let mut s = ReadScratch::default();
        for p in &peaks {
            assert!(
                read_at(&f.view(), p.at, (5.0, 100.0), &mut s).is_none(),
                "{p:?}"
            );
        }
    }
}
