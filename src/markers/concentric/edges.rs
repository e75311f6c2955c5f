//! Stage 0–1: the frame's edges and their ellipses. [`find_ellipses`] (blur, Canny, junctions
//! split, contours traced from Canny's edge pixels, an ellipse fitted to each) on the frame or a
//! region of it; [`coarse_region`], the same at half resolution with strong edges only, which
//! gives the candidates of a near marker and the region round a farther one. Takes the gray
//! frame and the lent buffers; gives ellipses in `scratch.own.ellipses` (and the coarse
//! candidates in `scratch.own.coarse_found`).

use super::*;

/// Stage 1: ellipses of the frame's edge contours, into `scratch.own.ellipses`.
pub fn find_ellipses(frame: &ImageView<'_, u8>, params: &ConcentricParams, scratch: &mut Work) {
    blur5(frame, &mut scratch.blur_tmp, &mut scratch.blurred);
    canny(
        &scratch.blurred.view(),
        &params.canny,
        &mut scratch.canny,
        &mut scratch.binary,
    );
    ellipses_of_edges(params, scratch);
}

/// The rest of [`find_ellipses`] on the edge map in `scratch.binary` (and its edge pixels in
/// `scratch.canny`): junctions split, contours traced, an ellipse fitted to each.
pub(super) fn ellipses_of_edges(params: &ConcentricParams, scratch: &mut Work) {
    scratch.own.ellipses.clear();
    split_junctions_of(
        &mut scratch.binary,
        scratch.canny.edge_pixels(),
        &mut scratch.junctions,
    );
    // A few thousand edge pixels in the frame: the tracer visits them, not every pixel.
    scratch.contours.find_listed(
        &scratch.binary.view(),
        scratch.canny.edge_pixels_in_raster_order(),
    );
    let min_extent = (2.0 * params.min_radius_px) as i32;
    for i in 0..scratch.contours.contours.len() {
        let info = scratch.contours.contours[i];
        if info.end - info.start < 6 {
            continue;
        }
        let pts = scratch.contours.points_of(i);
        let (mut c0, mut c1, mut r0, mut r1) = (i32::MAX, i32::MIN, i32::MAX, i32::MIN);
        for &(c, r) in pts {
            c0 = c0.min(c);
            c1 = c1.max(c);
            r0 = r0.min(r);
            r1 = r1.max(r);
        }
        if c1 - c0 < min_extent || r1 - r0 < min_extent {
            continue;
        }
        // Outer borders (the paper's hierarchy level 1), and a hole border where its outer
        // border gave no ellipse (never both sides of one edge loop, which would be the same
        // ellipse twice): a small circle whose edge touches the ring's inner edge (a pixel away
        // at 10 m) merges with it into one outer border, but its hole stays apart; and under
        // motion blur a small circle's edge loop comes out torn on its outer side, a notch or
        // a spur, round on its inner one (`blur`: 85 -> 87 of 90 frames found, where the
        // hole was taken only inside an outer border twice its size).
        if info.is_hole {
            let Some(parent) = info.parent else {
                continue;
            };
            if scratch
                .own
                .ellipses
                .binary_search_by_key(&parent, |e| e.contour)
                .is_ok()
            {
                continue;
            }
        }
        scratch.points.clear();
        scratch
            .points
            .extend(pts.iter().map(|&(c, r)| Vector2::new(c as f64, r as f64)));
        let Some(conic) = fit_ellipse(&scratch.points) else {
            continue;
        };
        let Some(e) = conic.ellipse() else {
            continue;
        };
        if e.b < params.min_radius_px || e.a > 8.0 * e.b {
            continue;
        }
        // The contour must go round the ellipse: its extent matches the ellipse's bounding box.
        let (half_w, half_h) = e.half_extents();
        if ((c1 - c0) as f64) < 1.4 * half_w || ((r1 - r0) as f64) < 1.4 * half_h {
            continue;
        }
        let rms = (scratch
            .points
            .iter()
            .map(|p| conic.sampson_distance(p).powi(2))
            .sum::<f64>()
            / scratch.points.len() as f64)
            .sqrt();
        if rms <= params.max_fit_rms_px + params.max_fit_rms_ratio * e.a {
            scratch.own.ellipses.push(ContourEllipse {
                ellipse: e,
                contour: i,
            });
        }
    }
}

/// Frames of at least this many pixels are searched at half resolution first
/// ([`ConcentricParams::coarse_first`]); on smaller ones (a tracked region) the whole search
/// costs little.
pub const COARSE_MIN_PIXELS: usize = 200_000;
/// The coarse pass's region is searched alone only while it covers at most this share of the
/// frame.
pub(super) const COARSE_MAX_AREA_RATIO: f64 = 0.9;
/// Margin round each coarse ellipse's bounding box: this fraction of its larger side, plus
/// [`COARSE_MARGIN_PX`].
pub(super) const COARSE_MARGIN_RATIO: f64 = 0.25;
pub(super) const COARSE_MARGIN_PX: f64 = 8.0;
/// Radius ratios of a smaller concentric ellipse to a bigger one that make the bigger one a
/// seed of the coarse pass, each with room for the coarse fits' error: the ring's inner edge
/// to its outer one (the seed is the ring), and the central disk or the replica's outer edge to
/// either ring edge, 0.30 to 0.38, or the replica's central disk to the central disk (the seed
/// may be the central disk, a third of the ring: the marker may reach [`CENTRAL_REACH`] times
/// as far).
pub(super) const RING_PAIR_RATIOS: std::ops::RangeInclusive<f64> =
    RING_INNER_RATIO - 2.0 * RING_RATIO_TOL..=RING_INNER_RATIO + 2.0 * RING_RATIO_TOL;
pub(super) const CENTRAL_PAIR_RATIOS: std::ops::RangeInclusive<f64> = 0.26..=0.42;
pub(super) const CENTRAL_REACH: f64 = 1.0 / CENTRAL_RATIO;
/// The Canny floor ([`CannyParams::min_high`]) of the strong edges, as a multiple of the
/// frame's: the coarse pass's, and the whole frame's first look.
pub(super) const COARSE_MIN_HIGH_FACTOR: f64 = 4.0;

/// `canny` with the floor of the strong edges ([`COARSE_MIN_HIGH_FACTOR`]).
pub(super) fn strong_edges(canny: &CannyParams) -> CannyParams {
    CannyParams {
        min_high: COARSE_MIN_HIGH_FACTOR * canny.min_high,
        ..*canny
    }
}
/// Largest difference of axis ratios (b/a) of the two ellipses of a coarse seed pair: circles
/// of one plane look about equally round.
pub(super) const COARSE_ROUNDNESS_TOL: f64 = 0.2;

/// The coarse pass: ellipses of the frame at half resolution ([`find_ellipses`] on 2×2 means),
/// in the frame's pixels, and their candidates into `scratch.own.coarse_found`; the regions of
/// the frame (col, row, width, height) to search at full resolution into
/// `scratch.own.regions`, most promising first: round every candidate's ring and every ellipse
/// that has a concentric partner at one of the marker's radius ratios (`RING_PAIR_RATIOS`,
/// `CENTRAL_PAIR_RATIOS`; a marker has several pairs: the ring's edges, the central disk, the
/// replica's), and every lone ring with inner circles inside ([`LONE_RING_MIN_INNER`]), each
/// grown to where the marker may reach, margins included, overlapping ones merged; a
/// candidate's ring first, then a ring's edges, then a possible central disk, then a lone
/// ring, and among those the regions with more seeds first. At most [`MAX_REGIONS`], together at most
/// [`REGIONS_MAX_AREA_RATIO`] of the frame (the first always), none covering most of the frame.
/// Returns the first region, if any.
pub fn coarse_region(
    frame: &ImageView<'_, u8>,
    params: &ConcentricParams,
    scratch: &mut Work,
) -> Option<(usize, usize, usize, usize)> {
    let coarse = scratch.own.coarse.get_or_insert_with(Default::default);
    halve(frame, &mut coarse.blur_tmp, &mut scratch.half);
    // Strong edges only: the marker's black on white, not the ground's texture, which at half
    // resolution is twice as steep and gave as many edges as the whole frame.
    let coarse_params = ConcentricParams {
        canny: strong_edges(&params.canny),
        ..*params
    };
    // The strongest at most: on textured ground those above the floor are 4–5% of the half
    // frame, and the print's black on white is among the strongest.
    blur5(
        &scratch.half.view(),
        &mut coarse.blur_tmp,
        &mut coarse.blurred,
    );
    canny_suppress(
        &coarse.blurred.view(),
        &coarse_params.canny,
        &mut coarse.canny,
    );
    canny_hysteresis_seeded(
        &coarse_params.canny,
        COARSE_MAX_SEEDS,
        &mut coarse.canny,
        &mut coarse.binary,
    );
    ellipses_of_edges(&coarse_params, coarse);
    // In the frame's pixels (a half-resolution pixel (c, r) spans frame pixels 2c and 2c + 1),
    // and the candidates they make.
    scratch.own.ellipses.clear();
    scratch
        .own
        .ellipses
        .extend(coarse.own.ellipses.iter().map(|e| ContourEllipse {
            ellipse: Ellipse {
                center: 2.0 * e.ellipse.center + Vector2::new(0.5, 0.5),
                a: 2.0 * e.ellipse.a,
                b: 2.0 * e.ellipse.b,
                angle: e.ellipse.angle,
            },
            contour: e.contour,
        }));
    scratch.own.coarse_found.clear();
    group_levels(
        &mut scratch.own.ellipses,
        params,
        &mut scratch.own.levels,
        &mut scratch.own.coarse_found,
    );
    let ellipses = &scratch.own.ellipses;
    // (box, class: 0 a candidate's ring, 1 a ring's outer edge, 2 a possible central disk,
    // 3 a lone ring; seeds merged into it).
    let seeds = &mut scratch.own.seeds;
    seeds.clear();
    // A candidate's ring is a seed too (its inner edge may be lost at half resolution).
    let rings = scratch
        .own
        .coarse_found
        .iter()
        .filter_map(|c| c.levels[0].as_ref().map(|l| (l.ring[0].ellipse, 1.0, 0u8)));
    let pairs = ellipses.iter().filter_map(|a| {
        // Which of the marker's ratios `a` is at to a smaller concentric ellipse (as the
        // bigger one) or to a bigger one (as the smaller one).
        let (mut ring_outer, mut ring_inner, mut central) = (false, false, false);
        for b in ellipses {
            let roundness = |e: &Ellipse| e.b / e.a;
            if (roundness(&a.ellipse) - roundness(&b.ellipse)).abs() >= COARSE_ROUNDNESS_TOL
                || !concentric(&a.ellipse, &b.ellipse, params.concentric_tol_ratio)
            {
                continue;
            }
            let (ra, rb) = (a.ellipse.mean_radius(), b.ellipse.mean_radius());
            ring_outer |= RING_PAIR_RATIOS.contains(&(rb / ra));
            ring_inner |= RING_PAIR_RATIOS.contains(&(ra / rb));
            central |= CENTRAL_PAIR_RATIOS.contains(&(rb / ra));
        }
        // A ring's outer edge reaches no farther than itself; its inner edge leaves the seed
        // to the outer one; only an ellipse of neither may be the central disk.
        if ring_outer {
            Some((a.ellipse, 1.0, 1u8))
        } else if central && !ring_inner {
            Some((a.ellipse, CENTRAL_REACH, 2u8))
        } else {
            None
        }
    });
    // A ring too thin at half resolution for its two edges (a far marker: they merge) shows
    // as one ellipse with some of its inner circles inside, where they should be.
    let lone_rings = ellipses.iter().enumerate().filter_map(|(i, a)| {
        let r = a.ellipse.mean_radius();
        if !LONE_RING_RADII_PX.contains(&r) {
            return None;
        }
        // `ellipses` is sorted biggest first (by `group_levels`).
        let inside = ellipses[i + 1..]
            .iter()
            .filter(|b| {
                let k = b.ellipse.mean_radius() / r;
                INNER_SIZE_RATIOS.contains(&k)
                    && (0.40..=0.80).contains(&a.ellipse.to_unit(&b.ellipse.center).norm())
            })
            .take(LONE_RING_MIN_INNER)
            .count();
        (inside >= LONE_RING_MIN_INNER).then_some((a.ellipse, 1.0, 3u8))
    });
    for (e, reach, class) in rings.chain(pairs).chain(lone_rings) {
        // Its bounding box grown to where the marker may reach, and the margins.
        let (half_w, half_h) = e.half_extents();
        let (half_w, half_h) = (reach * half_w, reach * half_h);
        let margin = COARSE_MARGIN_RATIO * 2.0 * half_w.max(half_h) + COARSE_MARGIN_PX;
        let (x, y) = (e.center.x, e.center.y);
        seeds.push((
            [
                x - half_w - margin,
                y - half_h - margin,
                x + half_w + margin,
                y + half_h + margin,
            ],
            class,
            1u32,
        ));
    }
    merge_overlapping(seeds);
    // Unstable (no buffer), ties by place for the same order on every run.
    seeds.sort_unstable_by(|a, b| {
        a.1.cmp(&b.1)
            .then(b.2.cmp(&a.2))
            .then(a.0[0].total_cmp(&b.0[0]))
            .then(a.0[1].total_cmp(&b.0[1]))
    });
    let (w, h) = (frame.width(), frame.height());
    let regions = &mut scratch.own.regions;
    regions.clear();
    let mut area = 0usize;
    for (b, ..) in seeds.iter() {
        let Some(r) = region_of_box((b[0], b[1], b[2], b[3]), w, h, COARSE_MAX_AREA_RATIO) else {
            continue;
        };
        if regions.len() == MAX_REGIONS
            || (!regions.is_empty()
                && (area + r.2 * r.3) as f64 > REGIONS_MAX_AREA_RATIO * (w * h) as f64)
        {
            break;
        }
        area += r.2 * r.3;
        regions.push(r);
    }
    regions.first().copied()
}

/// A frame whose strong edges' seeds (above the strong floor) are at most
/// this share of its pixels is faint or smooth: all its edges are searched when the strong
/// ones gave nothing (a print below the strong floor: dusk, night, haze, a shadow across it).
/// Photographed ground has ten times as many (4–6% of the frame), and all its edges would be
/// tens of thousands.
pub const FAINT_MAX_STRONG_EDGES: f64 = 0.005;

/// Mean radii, frame pixels, of a coarse ellipse that may be a far marker's ring whose two
/// edges merged at half resolution (a seed when [`LONE_RING_MIN_INNER`] smaller ellipses lie
/// where its inner circles would)...
pub(super) const LONE_RING_RADII_PX: std::ops::RangeInclusive<f64> = 10.0..=80.0;
/// ... and how many.
pub(super) const LONE_RING_MIN_INNER: usize = 2;

/// The coarse pass's hysteresis starts from at most this share of the half frame's pixels
/// (the strongest), its high threshold raised as far as that needs.
pub const COARSE_MAX_SEEDS: f64 = 0.01;

/// The search of all the whole frame's edges (a faint frame's) starts from at most this share
/// of its pixels (the strongest).
pub const WHOLE_MAX_SEEDS: f64 = 0.01;

/// The whole frame's strong-edge search starts from at most this share of its pixels (the
/// strongest), its high threshold raised as far as that needs.
pub const STRONG_MAX_SEEDS: f64 = 0.002;

/// At most this many regions round the coarse pass's pairs are searched at full resolution in
/// a frame...
pub const MAX_REGIONS: usize = 4;
/// ... together at most this share of the frame (beyond the first).
pub const REGIONS_MAX_AREA_RATIO: f64 = 0.5;

/// Merges the boxes of `seeds` that overlap (each into the union of both, the better class and
/// the pairs summed) until none do.
fn merge_overlapping(seeds: &mut Vec<([f64; 4], u8, u32)>) {
    let overlap =
        |a: &[f64; 4], b: &[f64; 4]| a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3];
    let mut i = 0;
    while i < seeds.len() {
        let mut merged = false;
        let mut j = i + 1;
        while j < seeds.len() {
            if overlap(&seeds[i].0, &seeds[j].0) {
                let (b, class, n) = seeds.swap_remove(j);
                let a = &mut seeds[i];
                a.0 = [
                    a.0[0].min(b[0]),
                    a.0[1].min(b[1]),
                    a.0[2].max(b[2]),
                    a.0[3].max(b[3]),
                ];
                a.1 = a.1.min(class);
                a.2 += n;
                merged = true;
            } else {
                j += 1;
            }
        }
        // A grown box may now overlap one checked against it before it grew: again from the
        // start (a frame has tens of pairs at most).
        i = if merged { 0 } else { i + 1 };
    }
}

/// Least semi-minor axis, frame pixels, of every inner circle of the candidates of the coarse
/// pass for them to be taken as they are.
pub(super) const COARSE_MIN_INNER_PX: f64 = 5.0;

/// The coarse pass's candidates (left in `scratch.own.coarse_found` by [`coarse_region`]) into
/// `out`, its contours into `scratch.contours` in the frame's pixels, when there are some and
/// every inner circle of each is at least [`COARSE_MIN_INNER_PX`] across its semi-minor axis
/// (that over [`NEST_RATIO`] for a candidate of one level); `false`, and nothing changed,
/// otherwise.
pub(super) fn coarse_candidates(scratch: &mut Work, out: &mut Vec<ConcentricCandidate>) -> bool {
    let Some(coarse) = scratch.own.coarse.as_ref() else {
        return false;
    };
    // A lone level must be big enough for a replica inside it to have been found too (or be
    // the replica itself): the full resolution would add the replica's keypoints to the pose.
    let big_enough = |c: &ConcentricCandidate| {
        let n_levels = c.levels.iter().flatten().count();
        let least = COARSE_MIN_INNER_PX / if n_levels > 1 { 1.0 } else { NEST_RATIO };
        c.levels
            .iter()
            .flatten()
            .all(|l| l.inner.iter().all(|k| k.ellipse.b >= least))
    };
    let found = &scratch.own.coarse_found;
    if found.is_empty() || !found.iter().all(big_enough) {
        return false;
    }
    out.extend_from_slice(found);
    // The keypoints fall back on a small circle's contour pixels.
    scratch
        .contours
        .contours
        .clone_from(&coarse.contours.contours);
    scratch.contours.points.clear();
    scratch.contours.points.extend(
        coarse
            .contours
            .points
            .iter()
            .map(|&(c, r)| (2 * c + 1, 2 * r + 1)),
    );
    true
}
