//! Paper 001's night path (section 3.3, Figure 8), each stage its own function: a threshold
//! from the region's brightness histogram ([`threshold_of`]), the binarised region's isolated
//! noise points removed by the hit-and-miss transform and the rest dilated
//! ([`segment`]), the white components' centroids as rough centres and their extents as widths
//! ([`label_blobs`]), and the direction from the midpoint K of the arc AB that the widest white
//! sub-profile spans on a profile at 0.4 of the width ([`arc_direction`]).
//!
//! The paper stops at the rough centre and direction; the family goes on from each rough
//! centre to the profile checker's circles and the fans' edges, for the keypoints of a full
//! pose (see the family's docs). No Kalman filter at night: the paper found that it hurts there.

use nalgebra::Vector2;

use super::profile::{sample_circle, sub_profiles, sub_profiles_at, SubProfile, SAMPLES};
use crate::image::{GrayImage, ImageView};
use crate::imgproc::integral::RowBand;
use crate::imgproc::morphology::{dilate_square, remove_hits, ISOLATED_POINT};
use crate::imgproc::threshold::{histogram, otsu_of_histogram, ratio_threshold_bright};

/// A white component of the segmented region.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Blob {
    /// The centroid of its pixels, pixels of the segmented image.
    pub centre: Vector2<f64>,
    /// Its extent, the bounding box's width and height, pixels.
    pub extent: (usize, usize),
    /// The bounding box's centre, pixels.
    pub box_centre: Vector2<f64>,
    /// Its pixels.
    pub pixels: usize,
}

impl Blob {
    /// Its pixels over its bounding box's.
    pub fn fill(&self) -> f64 {
        self.pixels as f64 / (self.extent.0 * self.extent.1).max(1) as f64
    }
}

/// A run of foreground pixels on one row, and its provisional label.
#[derive(Clone, Copy, Debug, Default)]
struct Run {
    c0: u32,
    /// One past the last pixel.
    c1: u32,
    label: u32,
}

/// What a label has gathered.
#[derive(Clone, Copy, Debug)]
struct Stats {
    n: u64,
    sx: u64,
    sy: u64,
    x0: u32,
    x1: u32,
    y0: u32,
    y1: u32,
}

impl Stats {
    fn merge(&mut self, o: &Stats) {
        self.n += o.n;
        self.sx += o.sx;
        self.sy += o.sy;
        self.x0 = self.x0.min(o.x0);
        self.x1 = self.x1.max(o.x1);
        self.y0 = self.y0.min(o.y0);
        self.y1 = self.y1.max(o.y1);
    }
}

/// Buffers of the night path, reused from frame to frame.
#[derive(Clone, Debug, Default)]
pub struct NightScratch {
    /// The region's brightness histogram.
    hist: Vec<u64>,
    /// The region binarised.
    binary: GrayImage,
    /// The hit-and-miss transform's hits.
    hits: GrayImage,
    /// The binarised region less its isolated points.
    pub cleaned: GrayImage,
    /// `cleaned` dilated.
    pub dilated: GrayImage,
    tmp: GrayImage,
    band: RowBand,
    runs_prev: Vec<Run>,
    runs_cur: Vec<Run>,
    parent: Vec<u32>,
    stats: Vec<Stats>,
    /// The components found last, most pixels first.
    pub blobs: Vec<Blob>,
    values: Vec<f64>,
    subs: Vec<SubProfile>,
}

impl NightScratch {
    /// Room for a region of `width` × `height` once.
    pub fn reserve(&mut self, width: usize, height: usize) {
        for image in [
            &mut self.binary,
            &mut self.hits,
            &mut self.cleaned,
            &mut self.dilated,
            &mut self.tmp,
        ] {
            image.reserve(width, height);
        }
        self.hist.resize(256, 0);
        self.values.resize(SAMPLES, 0.0);
        // At most a run every other pixel of a row, and as many labels and components (the
        // room reserved, not touched: the pages a frame does not use are never made).
        let row_runs = width.div_ceil(2);
        let runs = row_runs * height;
        for v in [&mut self.runs_prev, &mut self.runs_cur] {
            v.reserve(row_runs.saturating_sub(v.len()));
        }
        self.parent.reserve(runs.saturating_sub(self.parent.len()));
        self.stats.reserve(runs.saturating_sub(self.stats.len()));
        self.blobs.reserve(runs.saturating_sub(self.blobs.len()));
    }
}

/// The adaptive threshold of a region from its brightness histogram: Otsu's level of the
/// levels `from` and above (0: the whole histogram; above a first threshold, it splits the
/// brighter class again, which parts a white print from lit ground that the first took with
/// it).
pub fn threshold_of(region: &ImageView<'_, u8>, from: u8, scratch: &mut NightScratch) -> u8 {
    scratch.hist.resize(256, 0);
    let hist: &mut [u64; 256] = (&mut scratch.hist[..256])
        .try_into()
        .expect("the histogram has 256 levels");
    if from == 0 {
        histogram(region, hist);
    }
    otsu_of_histogram(hist, from)
}

/// `region` binarised at `threshold` (a pixel above it is white) into `scratch.binary`.
pub fn binarise(region: &ImageView<'_, u8>, threshold: u8, scratch: &mut NightScratch) {
    let (w, h) = (region.width(), region.height());
    scratch.binary.resize(w, h);
    for row in 0..h {
        for (b, &p) in scratch.binary.row_mut(row).iter_mut().zip(region.row(row)) {
            *b = if p > threshold { 255 } else { 0 };
        }
    }
}

/// `region` binarised against its surroundings into `scratch.binary`: white where a pixel is
/// over `ratio` times the mean of the `window_px` square about it (and over `floor`), the
/// threshold that follows a lamp's fall-off over the whole frame.
pub fn binarise_local(
    region: &ImageView<'_, u8>,
    window_px: usize,
    ratio: f64,
    floor: u8,
    scratch: &mut NightScratch,
) {
    ratio_threshold_bright(
        region,
        window_px,
        ratio,
        floor,
        &mut scratch.band,
        &mut scratch.binary,
    );
}

/// The segmentation of `scratch.binary` ([`binarise`], [`binarise_local`]): its isolated points
/// (noise) removed by the hit-and-miss transform into `scratch.cleaned`, that dilated by a
/// (2·`dilate_px` + 1)² square into `scratch.dilated`, and the dilated image's 8-connected
/// white components of at least `min_pixels` into `scratch.blobs`, most pixels first.
pub fn segment(dilate_px: usize, min_pixels: usize, scratch: &mut NightScratch) {
    remove_hits(
        &scratch.binary.view(),
        &ISOLATED_POINT,
        &mut scratch.hits,
        &mut scratch.cleaned,
    );
    dilate_square(
        &scratch.cleaned.view(),
        dilate_px,
        &mut scratch.tmp,
        &mut scratch.dilated,
    );
    let dilated = std::mem::take(&mut scratch.dilated);
    label_blobs(&dilated.view(), min_pixels, scratch);
    scratch.dilated = dilated;
}

/// The 8-connected white (non-zero) components of `binary` with at least `min_pixels` pixels
/// into `scratch.blobs`, most pixels first: runs of each row joined to the runs of the row
/// above that they touch, by union–find over the runs' labels.
pub fn label_blobs(binary: &ImageView<'_, u8>, min_pixels: usize, scratch: &mut NightScratch) {
    scratch.parent.clear();
    scratch.stats.clear();
    scratch.runs_prev.clear();
    scratch.blobs.clear();
    fn root(parent: &mut [u32], mut a: u32) -> u32 {
        while parent[a as usize] != a {
            let up = parent[parent[a as usize] as usize];
            parent[a as usize] = up;
            a = up;
        }
        a
    }
    for row in 0..binary.height() {
        let pixels = binary.row(row);
        scratch.runs_cur.clear();
        let (mut c, mut above) = (0, 0);
        while c < pixels.len() {
            if pixels[c] == 0 {
                c += 1;
                continue;
            }
            let c0 = c;
            while c < pixels.len() && pixels[c] != 0 {
                c += 1;
            }
            let label = scratch.parent.len() as u32;
            scratch.parent.push(label);
            let (a, b) = (c0 as u64, c as u64);
            scratch.stats.push(Stats {
                n: b - a,
                // Σ x over [a, b).
                sx: (a + b - 1) * (b - a) / 2,
                sy: row as u64 * (b - a),
                x0: c0 as u32,
                x1: c as u32 - 1,
                y0: row as u32,
                y1: row as u32,
            });
            let run = Run {
                c0: c0 as u32,
                c1: c as u32,
                label,
            };
            // The runs above that touch this one, 8-connected: [p.c0, p.c1) and [c0 − 1, c + 1)
            // overlap. Both rows' runs are in order: the ones ending left of this one are passed
            // for good.
            while above < scratch.runs_prev.len() && scratch.runs_prev[above].c1 < run.c0 {
                above += 1;
            }
            for p in scratch.runs_prev[above..]
                .iter()
                .take_while(|p| p.c0 <= run.c1)
            {
                let (ra, rb) = (
                    root(&mut scratch.parent, p.label),
                    root(&mut scratch.parent, run.label),
                );
                if ra != rb {
                    // The smaller label the root: a set's root is its first label.
                    scratch.parent[ra.max(rb) as usize] = ra.min(rb);
                }
            }
            scratch.runs_cur.push(run);
        }
        std::mem::swap(&mut scratch.runs_prev, &mut scratch.runs_cur);
    }
    // Each label's statistics into its root's (a root is the smallest label of its set, so it
    // comes first), then the roots out.
    for k in 0..scratch.parent.len() {
        let r = root(&mut scratch.parent, k as u32) as usize;
        if r != k {
            let s = scratch.stats[k];
            scratch.stats[r].merge(&s);
        }
    }
    for (k, s) in scratch.stats.iter().enumerate() {
        if scratch.parent[k] as usize != k || (s.n as usize) < min_pixels.max(1) {
            continue;
        }
        scratch.blobs.push(Blob {
            centre: Vector2::new(s.sx as f64 / s.n as f64, s.sy as f64 / s.n as f64),
            extent: ((s.x1 - s.x0 + 1) as usize, (s.y1 - s.y0 + 1) as usize),
            box_centre: Vector2::new(0.5 * f64::from(s.x0 + s.x1), 0.5 * f64::from(s.y0 + s.y1)),
            pixels: s.n as usize,
        });
    }
    scratch
        .blobs
        .sort_unstable_by_key(|b| std::cmp::Reverse(b.pixels));
}

/// Where A and B are and where the direction points (the paper's Figure 10): the profile of
/// radius `radius` about `centre` in `frame`, binarised at `threshold` (the midrange of its
/// values for `None`); A and B the ends of its
/// widest white sub-profile (at night, after dilation, the paper's marker shows one black and
/// one white), K the midpoint of the arc from A to B. Degrees on the profile as sampled
/// (counter-clockwise on screen), `(A, B, K)` with K in [0, 360); `None` when the circle leaves
/// the frame or the profile is all one code.
pub fn arc_direction(
    frame: &ImageView<'_, u8>,
    centre: Vector2<f64>,
    radius: f64,
    threshold: Option<f64>,
    scratch: &mut NightScratch,
) -> Option<(f64, f64, f64)> {
    scratch.values.resize(SAMPLES, 0.0);
    let values: &mut [f64; SAMPLES] = scratch.values.as_mut_slice().try_into().ok()?;
    if !sample_circle(frame, centre, radius, values) {
        return None;
    }
    match threshold {
        Some(t) => sub_profiles_at(values, t, &mut scratch.subs),
        None => {
            sub_profiles(values, &mut scratch.subs);
        }
    }
    let widest = scratch
        .subs
        .iter()
        .filter(|s| s.white)
        .max_by(|a, b| a.width_deg().total_cmp(&b.width_deg()))?;
    let (a, b) = (widest.start_deg, widest.end_deg);
    Some((
        a.rem_euclid(360.0),
        b.rem_euclid(360.0),
        (0.5 * (a + b)).rem_euclid(360.0),
    ))
}

/// The angle from `a` to `b`, degrees in [0, 180].
pub fn angle_gap_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::sample_bilinear;
    use crate::markers::sectors::SectorLayout;

    /// A `w`×`h` night frame: dark ground (`ground`) under a lamp whose light falls from 1.5 on
    /// the right edge to 0.5 on the left, the print (white `white`, ink 4) `side` pixels wide at
    /// `centre` turned `turn_deg` counter-clockwise on screen, and noise from `seed`.
    fn night_frame(
        (w, h): (usize, usize),
        centre: (f64, f64),
        side: f64,
        turn_deg: f64,
        (ground, white): (f64, f64),
        seed: u64,
    ) -> GrayImage {
        let px = 256;
        let print = SectorLayout { side_m: 1.0 }.texture(px);
        let (c, s) = (turn_deg.to_radians().cos(), turn_deg.to_radians().sin());
        let mut rng = crate::random::SplitMix64::new(seed);
        GrayImage::from_fn(w, h, |x, y| {
            let (dx, dy) = (x as f64 - centre.0, y as f64 - centre.1);
            // Screen counter-clockwise is page counter-clockwise (y down on both).
            let (u, v) = (c * dx - s * dy, s * dx + c * dy);
            let (tu, tv) = (
                u / side * px as f64 + px as f64 / 2.0 - 0.5,
                v / side * px as f64 + px as f64 / 2.0 - 0.5,
            );
            let lamp = 0.5 + x as f64 / (w - 1) as f64;
            let level = if tu < 0.0 || tv < 0.0 || tu > px as f64 - 1.0 || tv > px as f64 - 1.0 {
                ground * (1.0 + 0.3 * (((x / 9 + y / 13) % 3) as f64 - 1.0))
            } else {
                let p = sample_bilinear(&print.view(), tu, tv) / 255.0;
                4.0 + p * (white - 4.0)
            };
            (lamp * level + 6.0 * (rng.uniform() - 0.5)).clamp(0.0, 255.0) as u8
        })
    }

    #[test]
    fn components_are_measured_and_joined_through_corners_and_below() {
        // A 10×6 block; a "U" whose arms meet only on the row below them; a diagonal pair (one
        // component, 8-connected); and a single pixel under `min_pixels`.
        let on = |c: usize, r: usize| {
            let block = (2..12).contains(&c) && (2..8).contains(&r);
            let u = ((20..22).contains(&c) || (26..28).contains(&c)) && (2..8).contains(&r)
                || (20..28).contains(&c) && r == 8;
            let pair = (c, r) == (40, 3) || (c, r) == (41, 4);
            block || u || pair || (c, r) == (50, 10)
        };
        let img = GrayImage::from_fn(60, 14, |c, r| if on(c, r) { 255 } else { 0 });
        let mut s = NightScratch::default();
        label_blobs(&img.view(), 2, &mut s);
        assert_eq!(s.blobs.len(), 3, "{:?}", s.blobs);
        let block = s.blobs[0];
        assert_eq!((block.pixels, block.extent), (60, (10, 6)));
        assert!((block.centre - Vector2::new(6.5, 4.5)).norm() < 1e-9);
        assert!((block.box_centre - block.centre).norm() < 1e-9);
        let u = s.blobs[1];
        assert_eq!((u.pixels, u.extent), (2 * 2 * 6 + 8, (8, 7)));
        // The "U"'s pixels sit lower than its box's middle.
        assert!((u.box_centre - Vector2::new(23.5, 5.0)).norm() < 1e-9);
        assert!(u.centre.y > u.box_centre.y);
        let pair = s.blobs[2];
        assert_eq!((pair.pixels, pair.extent), (2, (2, 2)));
        assert!((pair.centre - Vector2::new(40.5, 3.5)).norm() < 1e-9);
    }

    #[test]
    fn the_segmentation_drops_the_noise_and_keeps_the_print() {
        let frame = night_frame((320, 240), (190.0, 110.0), 90.0, 20.0, (14.0, 70.0), 3);
        let mut s = NightScratch::default();
        // The paper's threshold from the histogram, and the ratio to the local mean.
        let t = threshold_of(&frame.view(), 0, &mut s);
        assert!((10..60).contains(&t), "threshold {t}");
        for local in [false, true] {
            if local {
                binarise_local(&frame.view(), 61, 1.3, 6, &mut s);
            } else {
                binarise(&frame.view(), t, &mut s);
            }
            segment(1, 24, &mut s);
            // The print, turned 20°, spans about (cos 20° + sin 20°)·90 px.
            let print = s
                .blobs
                .iter()
                .find(|b| (b.centre - Vector2::new(190.0, 110.0)).norm() < 10.0)
                .unwrap_or_else(|| panic!("local {local}: no print among {:?}", s.blobs));
            let span = (20f64.to_radians().cos() + 20f64.to_radians().sin()) * 90.0;
            for e in [print.extent.0, print.extent.1] {
                assert!(
                    (e as f64 - span).abs() < 12.0,
                    "local {local}: {:?}",
                    print.extent
                );
            }
            // No isolated points are left of the noise.
            let isolated = (1..239)
                .flat_map(|r| (1..319).map(move |c| (c, r)))
                .filter(|&(c, r)| {
                    let v = s.cleaned.view();
                    v.at(c, r) != 0
                        && (0..9).all(|k| k == 4 || v.at(c + k % 3 - 1, r + k / 3 - 1) == 0)
                })
                .count();
            assert_eq!(isolated, 0, "local {local}");
        }
    }

    #[test]
    fn the_arc_ab_points_the_way() {
        // The wide white sub-profile runs from 333.4° to 45° on the print (its bisector at
        // 9.2°): turned by θ, K is at 9.2° + θ on screen.
        for turn in [0.0, 75.0, 190.0, 300.0] {
            let frame = night_frame((240, 240), (120.0, 118.0), 110.0, turn, (14.0, 70.0), 5);
            let mut s = NightScratch::default();
            let t = threshold_of(&frame.view(), 0, &mut s);
            let (a, b, k) = arc_direction(
                &frame.view(),
                Vector2::new(120.0, 118.0),
                0.4 * 110.0,
                Some(f64::from(t)),
                &mut s,
            )
            .expect("a profile");
            let want = (9.217_474_411_461 + turn).rem_euclid(360.0);
            assert!(
                angle_gap_deg(k, want) < 3.0,
                "{turn}°: K at {k}, want {want}"
            );
            // A and B bound the 71.6° arc.
            let arc = (b - a).rem_euclid(360.0);
            assert!((arc - 71.57).abs() < 6.0, "{turn}°: arc {arc}");
        }
        // Off the frame, no profile.
        let frame = night_frame((100, 100), (50.0, 50.0), 60.0, 0.0, (14.0, 70.0), 1);
        let mut s = NightScratch::default();
        assert!(arc_direction(&frame.view(), Vector2::new(5.0, 5.0), 30.0, None, &mut s).is_none());
    }

    #[test]
    fn angle_gaps_wrap() {
        assert!((angle_gap_deg(350.0, 10.0) - 20.0).abs() < 1e-12);
        assert!((angle_gap_deg(10.0, 190.0) - 180.0).abs() < 1e-12);
        assert!(angle_gap_deg(42.0, 42.0).abs() < 1e-12);
    }
}
