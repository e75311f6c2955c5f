//! Border following with a two-level hierarchy (Suzuki & Abe, "Topological structural analysis
//! of digitized binary images by border following", CVGIP 1985).
//!
//! Foreground is every non-zero pixel, 8-connected; background is 4-connected. Each border is an
//! outer border (between a foreground component and the background around it) or a hole border
//! (between a component and a hole inside it). Contours come out in raster order of their first
//! pixel, each with its parent border, which is what OpenCV's `findContours` computes; the
//! two-level view of `RETR_CCOMP` (outer borders and their holes) is [`Contours::ccomp_parent`].

use crate::cpu::vectorised;
use crate::image::ImageView;

/// One traced border.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ContourInfo {
    /// Range of this contour's points in [`Contours::points`].
    pub start: usize,
    /// One past the last point.
    pub end: usize,
    /// True for a hole border.
    pub is_hole: bool,
    /// Index of the enclosing border, `None` for top-level outer borders.
    pub parent: Option<usize>,
}

/// All borders of a binary image; reuse one value across frames.
#[derive(Clone, Debug, Default)]
pub struct Contours {
    /// Border pixels of all contours, (col, row), in tracing order.
    pub points: Vec<(i32, i32)>,
    /// The contours.
    pub contours: Vec<ContourInfo>,
    /// Padded state of every pixel: [`BACKGROUND`], [`UNTRACED`], [`TRACED`] or
    /// [`TRACED_EAST`].
    codes: Vec<u8>,
    /// Suzuki–Abe's border number (NBD) of each traced pixel. Read only where `codes` says the
    /// pixel was traced in this frame, so it is never cleared: stale entries are never read.
    border: Vec<i32>,
    /// Whether `codes` is all [`BACKGROUND`] (as [`Self::find_listed`] leaves it).
    codes_clear: bool,
}

/// Not foreground.
const BACKGROUND: u8 = 0;
/// Foreground no border has passed yet (Suzuki–Abe's label 1).
const UNTRACED: u8 = 1;
/// On a border, its east neighbour not examined as background (the paper's label +NBD).
const TRACED: u8 = 2;
/// On a border whose east neighbour was examined and is background (the paper's label −NBD).
const TRACED_EAST: u8 = 3;

/// (row, index in the padded codes) of each of `pixels` (indices `row · w + column`,
/// increasing), the row walked alongside rather than divided out.
fn padded(pixels: &[u32], w: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
    let mut row = 0;
    pixels.iter().map(move |&p| {
        let p = p as usize;
        while p >= (row + 1) * w {
            row += 1;
        }
        (row, (row + 1) * (w + 2) + (p - row * w) + 1)
    })
}

/// Neighbour offsets (drow, dcol), counter-clockwise on screen starting east.
const DIRS: [(i32, i32); 8] = [
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
    (1, 0),
    (1, 1),
];

fn dir_of(dr: i32, dc: i32) -> usize {
    DIRS.iter()
        .position(|&d| d == (dr, dc))
        .expect("neighbour offsets are one of the eight directions")
}

impl Contours {
    /// The points of contour `i`.
    pub fn points_of(&self, i: usize) -> &[(i32, i32)] {
        let c = &self.contours[i];
        &self.points[c.start..c.end]
    }

    /// Parent in the two-level (`RETR_CCOMP`) hierarchy: a hole's parent is its outer border;
    /// outer borders have none (a component inside a hole is top level again).
    pub fn ccomp_parent(&self, i: usize) -> Option<usize> {
        let c = &self.contours[i];
        if c.is_hole {
            c.parent
        } else {
            None
        }
    }

    /// Traces every border of `binary` (non-zero = foreground), replacing previous contents.
    /// Compiled for AVX2 too ([`crate::cpu`]).
    pub fn find(&mut self, binary: &ImageView<'_, u8>) {
        find_borders(self, binary)
    }

    /// [`Self::find`] for a sparse image whose foreground pixels are known: `pixels` lists
    /// them as indices `row · width + column`, in raster order (increasing). The same borders
    /// in the same order, from visiting the listed pixels instead of scanning the frame: an
    /// edge map of a few thousand pixels in a frame of a million (a listed pixel that is zero
    /// in `binary` is background; an unlisted one is taken for background). A list that is not
    /// increasing or runs past the image is not trusted: the frame is scanned.
    pub fn find_listed(&mut self, binary: &ImageView<'_, u8>, pixels: &[u32]) {
        let (w, h) = (binary.width(), binary.height());
        let n = w * h;
        let increasing = pixels.windows(2).all(|p| p[0] < p[1]);
        if !increasing || pixels.last().is_some_and(|&p| p as usize >= n) {
            return self.find(binary);
        }
        self.points.clear();
        self.contours.clear();
        if n == 0 {
            return;
        }
        let pw = w + 2;
        let stride = pw as i32;
        // The codes stay background between calls; only the listed pixels are set, and reset
        // at the end.
        if !self.codes_clear || self.codes.len() != pw * (h + 2) {
            self.codes.clear();
            self.codes.resize(pw * (h + 2), BACKGROUND);
            self.border.resize(pw * (h + 2), 0);
        }
        self.codes_clear = false;
        for ((row, idx), &p) in padded(pixels, w).zip(pixels) {
            if binary.row(row)[p as usize - row * w] != 0 {
                self.codes[idx] = UNTRACED;
            }
        }
        // Suzuki–Abe's raster scan, visiting only foreground: a border starts at untraced
        // foreground beside background (outer to the west, else a hole) or at a traced pixel
        // whose east neighbour is background not yet examined (a hole); LNBD is the border of
        // the last traced pixel passed on the row. Codes change as borders are traced, so each
        // pixel is read when it is reached, as the scan reads it.
        let mut nbd: i32 = 1;
        let mut lnbd: i32 = 1;
        let mut current_row = usize::MAX;
        for (row, idx) in padded(pixels, w) {
            if row != current_row {
                current_row = row;
                lnbd = 1;
            }
            let f = self.codes[idx];
            if f == BACKGROUND {
                continue;
            }
            let (west, east) = (self.codes[idx - 1], self.codes[idx + 1]);
            let outer = f == UNTRACED && west == BACKGROUND;
            let hole = !outer && (f == UNTRACED || f == TRACED) && east == BACKGROUND;
            if !outer && !hole {
                if f != UNTRACED {
                    lnbd = self.border[idx];
                }
                continue;
            }
            let at = (row as i32 + 1, (idx % pw) as i32, idx);
            self.trace_border(at, hole, &mut nbd, &mut lnbd, stride);
        }
        // Tracing marks foreground only: resetting the listed pixels clears every code.
        for (_, idx) in padded(pixels, w) {
            self.codes[idx] = BACKGROUND;
        }
        self.codes_clear = true;
    }

    /// [`Self::find`]'s body, inlined into both of its versions.
    #[inline(always)]
    fn find_inline(&mut self, binary: &ImageView<'_, u8>) {
        self.points.clear();
        self.contours.clear();
        self.codes_clear = false;
        let (w, h) = (binary.width(), binary.height());
        if w == 0 || h == 0 {
            return;
        }
        // Padded codes: a one-pixel frame of background around the image. The paper's signed
        // labels are split into a byte per pixel, written for the whole frame, and the border
        // number, written only where a border passes (a quarter of the bytes to write and scan).
        let pw = w + 2;
        let ph = h + 2;
        // Every code is written here, the frame included, so the buffer is not cleared first.
        self.codes.resize(pw * ph, BACKGROUND);
        self.border.resize(pw * ph, 0);
        self.codes[..pw].fill(BACKGROUND);
        self.codes[(ph - 1) * pw..].fill(BACKGROUND);
        for row in 0..h {
            let src = binary.row(row);
            let dst = &mut self.codes[(row + 1) * pw..(row + 2) * pw];
            dst[0] = BACKGROUND;
            dst[pw - 1] = BACKGROUND;
            for (d, &s) in dst[1..=w].iter_mut().zip(src) {
                *d = s.min(UNTRACED);
            }
        }
        let stride = pw as i32;
        // Border numbers start at 2 (1 marks unvisited foreground); border k is contour k − 2.
        let mut nbd: i32 = 1;
        for i in 1..(ph - 1) as i32 {
            let mut lnbd: i32 = 1;
            let row_start = i as usize * pw;
            let mut j = 0usize;
            loop {
                j = next_start(
                    &self.codes[row_start..row_start + pw],
                    &self.border[row_start..row_start + pw],
                    j + 1,
                    &mut lnbd,
                );
                if j + 1 >= pw {
                    break;
                }
                let idx = row_start + j;
                let f = self.codes[idx];
                // `next_start` stops only where a border starts: an outer border at untraced
                // foreground with background to the west, else a hole border (background to
                // the east, not yet examined).
                let is_hole = !(f == UNTRACED && self.codes[idx - 1] == BACKGROUND);
                debug_assert!(!is_hole || (f != TRACED_EAST && self.codes[idx + 1] == BACKGROUND));
                self.trace_border((i, j as i32, idx), is_hole, &mut nbd, &mut lnbd, stride);
            }
        }
    }

    /// Traces the border that starts at padded pixel `at` = (row, column, index), a hole
    /// border or an outer one, as border number `nbd` + 1, and records it; `lnbd` is updated
    /// as Suzuki–Abe's step 4 says.
    #[inline(always)]
    fn trace_border(
        &mut self,
        at: (i32, i32, usize),
        hole: bool,
        nbd: &mut i32,
        lnbd: &mut i32,
        stride: i32,
    ) {
        let (i, j, idx) = at;
        if hole && self.codes[idx] == TRACED {
            *lnbd = self.border[idx];
        }
        let (dr, dc) = if hole { (0, 1) } else { (0, -1) };
        *nbd += 1;
        let parent = self.parent_for(hole, *lnbd);
        let first = self.points.len();
        self.follow(i, j, dr, dc, *nbd, stride);
        self.contours.push(ContourInfo {
            start: first,
            end: self.points.len(),
            is_hole: hole,
            parent,
        });
        if self.codes[idx] != UNTRACED {
            *lnbd = self.border[idx];
        }
    }

    /// Suzuki–Abe table 1: the parent of a new border from the last border met on the row.
    fn parent_for(&self, is_hole: bool, lnbd: i32) -> Option<usize> {
        if lnbd < 2 {
            // The frame: a hole border cannot have the frame as neighbour, outer borders are
            // top level.
            return None;
        }
        let last = (lnbd - 2) as usize;
        let last_is_hole = self.contours[last].is_hole;
        if is_hole == last_is_hole {
            self.contours[last].parent
        } else {
            Some(last)
        }
    }

    /// Steps 3.1–3.5 of the algorithm from (i, j) with the background neighbour (i+dr, j+dc).
    /// The tracer walks linear indices and carries the direction back to the previous pixel
    /// (the opposite of the step just taken) instead of recovering it from coordinates.
    #[inline(always)]
    fn follow(&mut self, i: i32, j: i32, dr: i32, dc: i32, nbd: i32, stride: i32) {
        let step: [isize; 8] = DIRS.map(|(r, c)| (r * stride + c) as isize);
        let start = (i * stride + j) as usize;
        let at = |p: usize, d: usize| p.wrapping_add_signed(step[d]);
        // 3.1: clockwise from the start neighbour for a non-zero pixel.
        let d0 = dir_of(dr, dc);
        let Some(d1) = (0..8)
            .map(|k| (d0 + 8 - k) % 8)
            .find(|&d| self.codes[at(start, d)] != BACKGROUND)
        else {
            // An isolated pixel.
            self.codes[start] = TRACED_EAST;
            self.border[start] = nbd;
            self.points.push((j - 1, i - 1));
            return;
        };
        let first = at(start, d1);
        // (i3, j3) at index `here`; `back` is the direction from it to the previous pixel.
        let (mut i3, mut j3, mut here, mut back) = (i, j, start, d1);
        loop {
            self.points.push((j3 - 1, i3 - 1));
            // 3.3: counter-clockwise from the neighbour after the previous pixel; the eighth
            // probe is the previous pixel itself, foreground, so the search always ends.
            let mut east_examined_zero = false;
            let mut d = back;
            for _ in 0..8 {
                d = (d + 1) % 8;
                if self.codes[at(here, d)] != BACKGROUND {
                    break;
                }
                if d == 0 {
                    east_examined_zero = true;
                }
            }
            // 3.4: mark the border pixel.
            if east_examined_zero {
                self.codes[here] = TRACED_EAST;
                self.border[here] = nbd;
            } else if self.codes[here] == UNTRACED {
                self.codes[here] = TRACED;
                self.border[here] = nbd;
            }
            // 3.5: back at the start with the same first step: done.
            let next = at(here, d);
            if next == start && here == first {
                break;
            }
            i3 += DIRS[d].0;
            j3 += DIRS[d].1;
            here = next;
            back = (d + 4) % 8;
        }
    }
}

vectorised! {
    fn find_borders(contours: &mut Contours, binary: &ImageView<'_, u8>) {
        contours.find_inline(binary)
    }
}

/// The first pixel at or after `from` (≥ 1) of a padded code row where a border starts:
/// untraced foreground beside background, or a traced pixel whose east neighbour is background
/// and was not examined (a hole border). `lnbd` becomes the border number of the last traced
/// pixel before it (Suzuki–Abe's LNBD), read from `border`, the row's border numbers; the
/// codes cannot change between two starts, so each word is read once. Background, and
/// untraced foreground between foreground, is passed sixteen pixels at a time where it can be,
/// else eight. `row.len() − 1` (the frame's column) when there is none.
#[inline(always)]
fn next_start(row: &[u8], border: &[i32], from: usize, lnbd: &mut i32) -> usize {
    const LOW: u64 = u64::from_le_bytes([1; 8]);
    let word = |k: usize| u64::from_le_bytes(row[k..k + 8].try_into().expect("eight bytes"));
    // Codes are 0..=3: per byte, bit 0 of (x | x >> 1) says non-zero, bit 1 of x traced, and
    // a traced byte with bit 0 clear is `TRACED`. Returns (starts, traced).
    let events = |here: u64, left: u64, right: u64| {
        let nonzero = |x: u64| (x | x >> 1) & LOW;
        let traced = (here >> 1) & LOW;
        let untraced = here & !(here >> 1) & LOW;
        let open = traced & !here;
        let starts = (untraced & !(nonzero(left) & nonzero(right))) | (open & !nonzero(right));
        (starts, traced)
    };
    // The traced pixels before the first start (all of them when there is none) set LNBD;
    // `at` is the first pixel of the bytes' lanes.
    let mut met = |at: usize, starts: u64, traced: u64| {
        let before = if starts == 0 {
            traced
        } else {
            traced & ((starts & starts.wrapping_neg()) - 1)
        };
        if before != 0 {
            *lnbd = border[at + (63 - before.leading_zeros() as usize) / 8];
        }
    };
    const RUN16: u128 = u128::from_le_bytes([UNTRACED; 16]);
    let mut k = from;
    while k + 9 <= row.len() {
        // Sixteen background pixels, or sixteen untraced ones between foreground, with one
        // compare and without the neighbours' words (`events` would find nothing there).
        if let Some(wide) = row.get(k..k + 17) {
            let wide = u128::from_le_bytes(wide[..16].try_into().expect("sixteen bytes"));
            if wide == 0 || (wide == RUN16 && row[k - 1] != BACKGROUND && row[k + 16] != BACKGROUND)
            {
                k += 16;
                continue;
            }
        }
        let (starts, traced) = events(word(k), word(k - 1), word(k + 1));
        met(k, starts, traced);
        if starts != 0 {
            return k + (starts.trailing_zeros() / 8) as usize;
        }
        k += 8;
    }
    let last = row.len() - 1;
    while k < last {
        let byte = |x: u8| u64::from(x);
        let (starts, traced) = events(byte(row[k]), byte(row[k - 1]), byte(row[k + 1]));
        met(k, starts, traced);
        if starts != 0 {
            return k;
        }
        k += 1;
    }
    last
}

/// Area enclosed by a closed polygon of pixel positions (shoelace, the m00 moment of OpenCV's
/// `contourArea`), always non-negative.
pub fn polygon_area(points: &[(i32, i32)]) -> f64 {
    let n = points.len();
    if n < 3 {
        return 0.0;
    }
    let mut twice = 0i64;
    for k in 0..n {
        let (x0, y0) = points[k];
        let (x1, y1) = points[(k + 1) % n];
        twice += x0 as i64 * y1 as i64 - x1 as i64 * y0 as i64;
    }
    (twice as f64 / 2.0).abs()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GrayImage;

    fn image(rows: &[&str]) -> GrayImage {
        let h = rows.len();
        let w = rows[0].len();
        GrayImage::from_fn(w, h, |c, r| {
            if rows[r].as_bytes()[c] == b'#' {
                255
            } else {
                0
            }
        })
    }

    #[test]
    fn filled_square_has_one_outer_border() {
        let img = image(&[".....", ".###.", ".###.", ".###.", "....."]);
        let mut c = Contours::default();
        c.find(&img.view());
        assert_eq!(c.contours.len(), 1);
        assert!(!c.contours[0].is_hole);
        assert_eq!(
            c.points_of(0),
            &[
                (1, 1),
                (1, 2),
                (1, 3),
                (2, 3),
                (3, 3),
                (3, 2),
                (3, 1),
                (2, 1)
            ]
        );
        assert_eq!(polygon_area(c.points_of(0)), 4.0);
    }

    #[test]
    fn ring_has_outer_border_and_hole_with_parent() {
        let img = image(&[
            ".......", ".#####.", ".#...#.", ".#.#.#.", ".#...#.", ".#####.", ".......",
        ]);
        let mut c = Contours::default();
        c.find(&img.view());
        assert_eq!(c.contours.len(), 3, "{:?}", c.contours);
        assert!(!c.contours[0].is_hole && c.contours[0].parent.is_none());
        assert!(c.contours[1].is_hole && c.contours[1].parent == Some(0));
        // The dot inside the hole: an outer border whose parent is the hole, top level in CCOMP.
        assert!(!c.contours[2].is_hole && c.contours[2].parent == Some(1));
        assert_eq!(c.points_of(2), &[(3, 3)]);
        assert_eq!(c.ccomp_parent(1), Some(0));
        assert_eq!(c.ccomp_parent(2), None);
    }

    proptest::proptest! {
        #[test]
        fn every_border_pixel_lies_on_a_traced_border(w in 1usize..40, h in 1usize..20, seed in 0u64..500, density in 0.02f64..0.7) {
            // Sparse and dense random images, with runs of background longer than the
            // scan's eight-pixel skip: every foreground pixel with a background 4-neighbour
            // (or on the image edge) is on some border, and every traced point is foreground.
            let mut rng = crate::random::SplitMix64::new(seed);
            let img = GrayImage::from_fn(w, h, |_, _| {
                if rng.range(0.0, 1.0) < density { 255 } else { 0 }
            });
            let mut c = Contours::default();
            c.find(&img.view());
            // A warm tracer, its labels left by a frame of another size, traces the same.
            let mut warm = Contours::default();
            warm.find(&GrayImage::filled(h + 3, w + 1, 255).view());
            warm.find(&img.view());
            proptest::prop_assert_eq!(&warm.points, &c.points);
            proptest::prop_assert_eq!(&warm.contours, &c.contours);
            let on = |x: i64, y: i64| {
                x >= 0 && y >= 0 && img.get(x as usize, y as usize) == Some(255)
            };
            let mut traced = std::collections::HashSet::new();
            for k in 0..c.contours.len() {
                for &(x, y) in c.points_of(k) {
                    proptest::prop_assert!(on(x as i64, y as i64));
                    traced.insert((x, y));
                }
            }
            for y in 0..h as i64 {
                for x in 0..w as i64 {
                    let border = on(x, y)
                        && [(1, 0), (-1, 0), (0, 1), (0, -1)]
                            .iter()
                            .any(|&(dx, dy)| !on(x + dx, y + dy));
                    if border {
                        proptest::prop_assert!(
                            traced.contains(&(x as i32, y as i32)),
                            "({x}, {y}) not traced"
                        );
                    }
                }
            }
        }
    }

    proptest::proptest! {
        #[test]
        fn listed_pixels_trace_what_the_scan_traces(
            w in 1usize..40, h in 1usize..20, seed in 0u64..500, density in 0.02f64..0.7,
        ) {
            // Random images and edge-like ones (thin rings, which nest); the tracer that
            // visits the listed foreground gives the scan's borders, hierarchy and order, warm
            // from a scanned frame and from a listed one of another size.
            let mut rng = crate::random::SplitMix64::new(seed);
            let rings = seed % 2 == 0;
            let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
            let img = GrayImage::from_fn(w, h, |c, r| {
                let d = (c as f64 - cx).hypot(r as f64 - cy);
                let on = if rings {
                    (d.round() as i64) % 3 == 0
                } else {
                    rng.range(0.0, 1.0) < density
                };
                if on { 255 } else { 0 }
            });
            let mut scanned = Contours::default();
            scanned.find(&img.view());
            let mut pixels: Vec<u32> =
                (0..w * h).filter(|&i| img.as_slice()[i] != 0).map(|i| i as u32).collect();
            let mut listed = Contours::default();
            listed.find(&GrayImage::filled(w + 2, h + 1, 255).view());
            listed.find_listed(&img.view(), &pixels);
            proptest::prop_assert_eq!(&listed.points, &scanned.points);
            proptest::prop_assert_eq!(&listed.contours, &scanned.contours);
            let other = GrayImage::filled(w + 1, h, 255);
            let all: Vec<u32> = (0..(w + 1) as u32 * h as u32).collect();
            listed.find_listed(&other.view(), &all);
            // Listed pixels that are zero count as background.
            pixels.extend((0..w * h).filter(|&i| img.as_slice()[i] == 0).map(|i| i as u32));
            pixels.sort_unstable();
            listed.find_listed(&img.view(), &pixels);
            proptest::prop_assert_eq!(&listed.points, &scanned.points);
            proptest::prop_assert_eq!(&listed.contours, &scanned.contours);
        }
    }

    #[test]
    fn a_list_out_of_order_or_past_the_image_is_scanned() {
        let img = image(&["....", ".##.", ".##.", "...."]);
        let mut scanned = Contours::default();
        scanned.find(&img.view());
        let mut c = Contours::default();
        for bad in [
            vec![6, 5, 9, 10],
            vec![5, 6, 9, 10, 16],
            vec![5, 5, 6, 9, 10],
        ] {
            c.find_listed(&img.view(), &bad);
            assert_eq!(c.contours, scanned.contours);
            assert_eq!(c.points, scanned.points);
        }
        // Unlisted foreground is background.
        c.find_listed(&img.view(), &[5, 6]);
        assert_eq!(c.contours.len(), 1);
        assert_eq!(c.points_of(0), &[(1, 1), (2, 1)]);
        c.find_listed(&GrayImage::new(0, 0).view(), &[]);
        assert!(c.contours.is_empty());
    }

    #[test]
    fn touching_the_image_edge_and_empty_images() {
        let img = image(&["##", "##"]);
        let mut c = Contours::default();
        c.find(&img.view());
        assert_eq!(c.contours.len(), 1);
        assert_eq!(c.points_of(0).len(), 4);
        c.find(&GrayImage::new(0, 0).view());
        assert!(c.contours.is_empty());
        c.find(&GrayImage::new(3, 3).view());
        assert!(c.contours.is_empty());
    }

    #[test]
    fn diagonal_line_is_one_component() {
        let img = image(&["#...", ".#..", "..#.", "...#"]);
        let mut c = Contours::default();
        c.find(&img.view());
        assert_eq!(c.contours.len(), 1);
    }
}
