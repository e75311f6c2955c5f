//! Paper 001's profile checker (section 3.2.2, steps 1–6): the gray values on a circle about a
//! centre, thresholded at the mean of their extremes, cut into sub-profiles; on the marker's
//! zone 2 a circle crosses 14, and the widest white one (P2–P3) gives the direction.
//!
//! Beyond the paper: the sub-profile boundaries are placed between samples where the values
//! cross the threshold (linear interpolation), the wide white must be clearly the widest (an
//! even fan of look-alike stripes names no direction), and the centre comes from two circles:
//! each boundary is where a fan edge (a straight ray from the marker's centre) crosses a circle,
//! so the boundaries of one index on two circles give that edge's line, and the fourteen lines
//! meet at the centre ([`centre_from_diameters`]). The paper's own construction (the lines M1M2 and
//! M3M4 through midpoints of chords) assumes the circle is centred already.

use nalgebra::{Matrix2, Vector2};

use super::SUB_PROFILES;
use crate::image::{sample_bilinear_inside, ImageView};

/// Samples on a circle (the paper's 360: one a degree).
pub const SAMPLES: usize = 360;

/// A run of one colour on a profile: from `start_deg` to `end_deg`, counter-clockwise
/// (`end_deg` may exceed 360 for the run across 0°).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SubProfile {
    /// Where it starts, degrees (sub-sample).
    pub start_deg: f64,
    /// Where it ends, degrees, > `start_deg`.
    pub end_deg: f64,
    /// Its code: white (above the threshold) or black.
    pub white: bool,
}

impl SubProfile {
    /// Its width, degrees.
    pub fn width_deg(&self) -> f64 {
        self.end_deg - self.start_deg
    }
}

/// The values on the circle of `radius` pixels about `centre`, one a degree counter-clockwise
/// on the page (sample k at (cx + r·cos k°, cy − r·sin k°), the marker's counter-clockwise for
/// a print seen from its front), into `out`; false (and `out` untouched) where the circle
/// leaves the frame.
pub fn sample_circle(
    frame: &ImageView<'_, u8>,
    centre: Vector2<f64>,
    radius: f64,
    out: &mut [f64; SAMPLES],
) -> bool {
    if !circle_inside(frame, centre, radius) {
        return false;
    }
    for (v, (c, s)) in out.iter_mut().zip(unit_circle()) {
        *v = sample_bilinear_inside(frame, centre.x + radius * c, centre.y - radius * s);
    }
    true
}

/// Every third sample of [`sample_circle`]'s circle: whether its code (at the mean of its
/// extremes) changes between [`COARSE_CHANGES`] times round it, contrast at least
/// `min_contrast`: a cheap test before the full profile (most circles a search reads are not
/// the marker's). False where the circle leaves the frame.
pub fn coarse_could_read(
    frame: &ImageView<'_, u8>,
    centre: Vector2<f64>,
    radius: f64,
    min_contrast: f64,
) -> bool {
    if !circle_inside(frame, centre, radius) {
        return false;
    }
    let mut values = [0.0; SAMPLES / 3];
    for (v, (c, s)) in values.iter_mut().zip(unit_circle().iter().step_by(3)) {
        *v = sample_bilinear_inside(frame, centre.x + radius * c, centre.y - radius * s);
    }
    let (lo, hi) = values
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    if hi - lo < min_contrast {
        return false;
    }
    let th = 0.5 * (lo + hi);
    let mut changes = 0;
    let mut prev = values[values.len() - 1] >= th;
    for &v in &values {
        let code = v >= th;
        changes += usize::from(code != prev);
        prev = code;
    }
    COARSE_CHANGES.contains(&changes)
}

/// The code changes [`coarse_could_read`] accepts on a circle of the marker's zone 2 sampled
/// every 3°: 14, or 12 when the narrowest sub-profiles (18.4° face-on, a third of it under a
/// steep tilt) fall between samples, or 16 where noise splits one.
pub const COARSE_CHANGES: std::ops::RangeInclusive<usize> = 10..=18;

/// Whether the circle of `radius` about `centre` lies inside `frame` (its samples need no
/// clamping).
fn circle_inside(frame: &ImageView<'_, u8>, centre: Vector2<f64>, radius: f64) -> bool {
    let (w, h) = (frame.width() as f64, frame.height() as f64);
    radius > 0.0
        && centre.x - radius >= 0.0
        && centre.y - radius >= 0.0
        && centre.x + radius <= w - 1.0
        && centre.y + radius <= h - 1.0
}

/// (cos k°, sin k°) for the [`SAMPLES`] angles, computed once.
fn unit_circle() -> &'static [(f64, f64); SAMPLES] {
    static UNIT: std::sync::OnceLock<[(f64, f64); SAMPLES]> = std::sync::OnceLock::new();
    UNIT.get_or_init(|| {
        std::array::from_fn(|k| {
            let a = (k as f64).to_radians();
            (a.cos(), a.sin())
        })
    })
}

/// Steps 2–4: the threshold (max + min)/2, the binarised profile, and its sub-profiles into
/// `out` (cleared first), the first one starting at the first boundary after 0°. Their number
/// C is `out.len()` (0 when the profile is all one code). Returns the contrast max − min.
pub fn sub_profiles(values: &[f64; SAMPLES], out: &mut Vec<SubProfile>) -> f64 {
    let (lo, hi) = values
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    sub_profiles_at(values, 0.5 * (lo + hi), out);
    hi - lo
}

/// Steps 3–4 with the threshold `th` given (the night path's, from the region's histogram):
/// the sub-profiles of the profile binarised at `th` into `out` (cleared first), as
/// [`sub_profiles`].
pub fn sub_profiles_at(values: &[f64; SAMPLES], th: f64, out: &mut Vec<SubProfile>) {
    out.clear();
    let code = |v: f64| v >= th;
    // Boundaries: where the code changes from sample k − 1 to k, at the crossing between them.
    let mut first: Option<(f64, bool)> = None;
    let mut last: Option<(f64, bool)> = None;
    for k in 0..SAMPLES {
        let (a, b) = (values[(k + SAMPLES - 1) % SAMPLES], values[k]);
        if code(a) == code(b) {
            continue;
        }
        let t = ((th - a) / (b - a)).clamp(0.0, 1.0);
        // Sample k − 1 sits at k − 1 degrees (for k = 0, at −1).
        let at = k as f64 - 1.0 + t;
        let white = code(b);
        if let Some((start, was_white)) = last {
            out.push(SubProfile {
                start_deg: start,
                end_deg: at,
                white: was_white,
            });
        } else {
            first = Some((at, white));
        }
        last = Some((at, white));
    }
    // The run from the last boundary round to the first (changes come in pairs on a circle).
    if let (Some((f, _)), Some((l, white))) = (first, last) {
        out.push(SubProfile {
            start_deg: l,
            end_deg: f + 360.0,
            white,
        });
    }
}

/// What a profile with the marker's 14 sub-profiles says ([`read`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reading {
    /// The boundaries P1…P14 (index n − 1), degrees on the profile as sampled: P2 where the
    /// wide white sub-profile starts, P3 where it ends, the rest counter-clockwise from there.
    pub boundaries_deg: [f64; SUB_PROFILES],
    /// The wide white sub-profile's bisector, degrees in [0, 360) (step 5's direction).
    pub direction_deg: f64,
    /// The wide white's width over the next widest white's.
    pub wide_ratio: f64,
}

/// The widest white sub-profile must be at least this many times the next widest (the
/// marker's: 71.6° against 26.6° face-on; under a 60° tilt 2 or more still).
pub const WIDE_RATIO: f64 = 1.6;

/// Step 5: the reading of `subs` when they are the marker's (C = 14, alternating, the widest
/// white at least [`WIDE_RATIO`] times the next widest); `None` otherwise.
pub fn read(subs: &[SubProfile]) -> Option<Reading> {
    if subs.len() != SUB_PROFILES {
        return None;
    }
    let (mut wide, mut widest, mut next) = (0, 0.0f64, 0.0f64);
    for (k, s) in subs.iter().enumerate().filter(|(_, s)| s.white) {
        let w = s.width_deg();
        if w > widest {
            next = widest;
            widest = w;
            wide = k;
        } else {
            next = next.max(w);
        }
    }
    if !(next > 0.0 && widest >= WIDE_RATIO * next) {
        return None;
    }
    let mut out = Reading {
        wide_ratio: widest / next,
        ..Reading::default()
    };
    // P2 starts the wide white; P3 ends it; P4… follow counter-clockwise; P1 last.
    for i in 0..SUB_PROFILES {
        let s = &subs[(wide + i) % SUB_PROFILES];
        let n = (i + 1) % SUB_PROFILES; // P_{n + 1} at index n
        out.boundaries_deg[n] = s.start_deg.rem_euclid(360.0);
    }
    let w = &subs[wide];
    out.direction_deg = (0.5 * (w.start_deg + w.end_deg)).rem_euclid(360.0);
    Some(out)
}

/// Where the boundary at `deg` on the circle of `radius` about `centre` lies, pixels.
pub fn boundary_px(centre: Vector2<f64>, radius: f64, deg: f64) -> Vector2<f64> {
    let a = deg.to_radians();
    centre + radius * Vector2::new(a.cos(), -a.sin())
}

/// Boundaries on opposite rays of the marker (P3 and P11, P4 and P12, …, P8 and P2): each
/// pair spans a straight line through the marker's centre, under any perspective.
pub const DIAMETERS: [(usize, usize); 6] = [(3, 11), (4, 12), (5, 13), (6, 14), (7, 1), (8, 2)];

/// The marker's centre from readings of it, each on the circle of its radius about its centre
/// (`(reading, centre, radius)`): the point nearest (least squares) the lines through each
/// reading's boundaries on opposite rays ([`DIAMETERS`]; the centre lies between each pair's
/// points, so their errors are not levered out to it). `None` for no reading or degenerate
/// lines.
pub fn centre_from_diameters(readings: &[(Reading, Vector2<f64>, f64)]) -> Option<Vector2<f64>> {
    let mut ata = Matrix2::zeros();
    let mut atb = Vector2::zeros();
    for (r, centre, radius) in readings {
        for (m, n) in DIAMETERS {
            let p = boundary_px(*centre, *radius, r.boundaries_deg[m - 1]);
            let q = boundary_px(*centre, *radius, r.boundaries_deg[n - 1]);
            let d = q - p;
            let len = d.norm();
            if !(len > 1e-9) {
                return None;
            }
            // The line's unit normal n: n·x = n·p.
            let normal = Vector2::new(-d.y, d.x) / len;
            ata += normal * normal.transpose();
            atb += normal * normal.dot(&p);
        }
    }
    if readings.is_empty() {
        return None;
    }
    let c = ata.try_inverse()? * atb;
    c.iter().all(|v| v.is_finite()).then_some(c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GrayImage;
    use crate::markers::sectors::{SectorLayout, PROFILE_RADIUS};

    /// The marker's print, `px` wide, placed at the centre of a `size`² white frame; its centre
    /// in the frame.
    fn frame(px: usize, size: usize, offset: (usize, usize)) -> (GrayImage, Vector2<f64>) {
        let print = SectorLayout { side_m: 1.0 }.texture(px);
        let mut f = GrayImage::from_fn(size, size, |_, _| 255);
        for r in 0..px {
            for c in 0..px {
                f.row_mut(r + offset.1)[c + offset.0] = print.view().at(c, r);
            }
        }
        let centre = Vector2::new(
            offset.0 as f64 + px as f64 / 2.0 - 0.5,
            offset.1 as f64 + px as f64 / 2.0 - 0.5,
        );
        (f, centre)
    }

    fn angle_diff(a: f64, b: f64) -> f64 {
        (a - b + 180.0).rem_euclid(360.0) - 180.0
    }

    #[test]
    fn the_profile_circle_crosses_fourteen_sub_profiles_where_the_layout_puts_them() {
        let (f, c) = frame(400, 440, (20, 20));
        let mut v = [0.0; SAMPLES];
        assert!(sample_circle(&f.view(), c, PROFILE_RADIUS * 400.0, &mut v));
        let mut subs = Vec::new();
        let contrast = sub_profiles(&v, &mut subs);
        assert!(contrast > 200.0);
        assert_eq!(subs.len(), 14, "{subs:?}");
        let r = read(&subs).expect("the marker's profile");
        for n in 1..=14 {
            let want = SectorLayout::boundary_deg(n);
            let got = r.boundaries_deg[n - 1];
            assert!(angle_diff(got, want).abs() < 0.3, "P{n}: {got} vs {want}");
        }
        // The wide white from 333.4° to 45°: its bisector at 9.2°.
        assert!(
            angle_diff(r.direction_deg, 9.217).abs() < 0.3,
            "{}",
            r.direction_deg
        );
        assert!(r.wide_ratio > 2.5);
    }

    #[test]
    fn other_circles_are_not_the_profile() {
        let (f, c) = frame(400, 440, (20, 20));
        let mut v = [0.0; SAMPLES];
        let mut subs = Vec::new();
        // Zone 1: 8 fans; zone 0: one black fan; outside the square: all white.
        for (r, n) in [(0.22, 8), (0.08, 2)] {
            assert!(sample_circle(&f.view(), c, r * 400.0, &mut v));
            sub_profiles(&v, &mut subs);
            assert_eq!(subs.len(), n, "radius {r}");
            assert!(read(&subs).is_none());
        }
        // The profile with one black sub-profile painted over (a smudge, a leaf): 12.
        assert!(sample_circle(&f.view(), c, 0.4 * 400.0, &mut v));
        let whole = v;
        for x in &mut v[180..207] {
            *x = 255.0;
        }
        sub_profiles(&v, &mut subs);
        assert_eq!(subs.len(), 12);
        assert!(read(&subs).is_none());
        // A boundary between the last sample and the first: the paper's count of changes
        // along the vector (step 4) gives 13 there; counted round the circle, still 14.
        let mut turned = [0.0; SAMPLES];
        for k in 0..SAMPLES {
            turned[k] = whole[(k + 64) % SAMPLES];
        }
        let linear = (1..SAMPLES)
            .filter(|&k| (turned[k] >= 127.5) != (turned[k - 1] >= 127.5))
            .count();
        assert_eq!(linear, 13);
        sub_profiles(&turned, &mut subs);
        assert_eq!(subs.len(), 14);
        assert!(read(&subs).is_some());
        // Fourteen alternating sub-profiles of even width name no direction.
        for (k, x) in v.iter_mut().enumerate() {
            *x = if (k * 14 / 360) % 2 == 0 { 20.0 } else { 230.0 };
        }
        sub_profiles(&v, &mut subs);
        assert_eq!(subs.len(), 14);
        assert!(read(&subs).is_none());
        // A circle out of the frame is not sampled.
        assert!(!sample_circle(&f.view(), c, 300.0, &mut v));
    }

    #[test]
    fn a_noisy_profile_still_reads_and_two_circles_find_the_centre() {
        let (mut f, c) = frame(200, 240, (20, 20));
        // Sensor noise: ±20 levels, deterministic.
        let mut state = 12345u64;
        for r in 0..240 {
            for x in f.row_mut(r) {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let n = ((state >> 33) % 41) as i32 - 20;
                *x = (*x as i32 + n).clamp(0, 255) as u8;
            }
        }
        // The template matching's centre 4 px off: both circles still in zone 2.
        let guess = c + Vector2::new(3.0, -2.5);
        let mut v = [0.0; SAMPLES];
        let mut subs = Vec::new();
        let mut reading = |radius: f64| {
            assert!(sample_circle(&f.view(), guess, radius, &mut v));
            sub_profiles(&v, &mut subs);
            read(&subs).unwrap_or_else(|| panic!("radius {radius}: {} sub-profiles", subs.len()))
        };
        let (ra, rb) = (0.35 * 200.0, 0.44 * 200.0);
        let (a, b) = (reading(ra), reading(rb));
        let one = centre_from_diameters(&[(a, guess, ra)]).expect("a centre");
        let both = centre_from_diameters(&[(a, guess, ra), (b, guess, rb)]).expect("a centre");
        assert!((one - c).norm() < 0.3, "one circle: {one} vs {c}");
        assert!((both - c).norm() < 0.2, "two circles: {both} vs {c}");
        assert!(centre_from_diameters(&[]).is_none());
    }
}
