//! Border following with a two-level hierarchy (Suzuki & Abe, "Topological structural analysis
//! of digitized binary images by border following", CVGIP 1985).
//!
//! Foreground is every non-zero pixel, 8-connected; background is 4-connected. Each border is an
//! outer border (between a foreground component and the background around it) or a hole border
//! (between a component and a hole inside it). Contours come out in raster order of their first
//! pixel, each with its parent border, which is what OpenCV's `findContours` computes; the
//! two-level view of `RETR_CCOMP` (outer borders and their holes) is [`Contours::ccomp_parent`].

use super::next_nonzero;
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
    labels: Vec<i32>,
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
    pub fn find(&mut self, binary: &ImageView<'_, u8>) {
        self.points.clear();
        self.contours.clear();
        let (w, h) = (binary.width(), binary.height());
        if w == 0 || h == 0 {
            return;
        }
        // Padded label image: a one-pixel frame of background around the image.
        let pw = w + 2;
        let ph = h + 2;
        // Every label is written here, the frame included, so the buffer is not cleared first.
        self.labels.resize(pw * ph, 0);
        self.labels[..pw].fill(0);
        self.labels[(ph - 1) * pw..].fill(0);
        for row in 0..h {
            let src = binary.row(row);
            let dst = &mut self.labels[(row + 1) * pw..(row + 2) * pw];
            dst[0] = 0;
            dst[pw - 1] = 0;
            for (d, &s) in dst[1..=w].iter_mut().zip(src) {
                *d = i32::from(s != 0);
            }
        }
        let stride = pw as i32;
        // Border numbers start at 2 (1 marks unvisited foreground); border k is contour k − 2.
        let mut nbd: i32 = 1;
        for i in 1..(ph - 1) as i32 {
            let mut lnbd: i32 = 1;
            // Labels are zero exactly where the binary image is (tracing relabels foreground
            // only), so runs of background are skipped on the bytes, a word at a time; runs of
            // untraced foreground on the labels, eight at a time.
            let src = binary.row(i as usize - 1);
            let mut j = 0i32;
            while j + 1 < (pw - 1) as i32 {
                j += 1;
                let col = j as usize - 1;
                if src[col] == 0 {
                    // On to the pixel before the next foreground one (the loop steps onto it).
                    j = next_nonzero(src, col + 1) as i32;
                    continue;
                }
                let idx = (i * stride + j) as usize;
                // Inside a run of untraced foreground nothing starts and nothing is last met:
                // eight such pixels (and the right neighbour of the last) are skipped at once.
                if j + 9 <= pw as i32
                    && self.labels[idx - 1] != 0
                    && self.labels[idx..idx + 9].iter().all(|&l| l == 1)
                {
                    j += 7;
                    continue;
                }
                let f = self.labels[idx];
                let start = if f == 1 && self.labels[idx - 1] == 0 {
                    Some((false, (0, -1)))
                } else if f >= 1 && self.labels[idx + 1] == 0 {
                    if f > 1 {
                        lnbd = f;
                    }
                    Some((true, (0, 1)))
                } else {
                    None
                };
                if let Some((is_hole, (dr, dc))) = start {
                    nbd += 1;
                    let parent = self.parent_for(is_hole, lnbd);
                    let first = self.points.len();
                    self.follow(i, j, dr, dc, nbd, stride);
                    self.contours.push(ContourInfo {
                        start: first,
                        end: self.points.len(),
                        is_hole,
                        parent,
                    });
                }
                let f = self.labels[idx];
                if f != 1 {
                    lnbd = f.abs();
                }
            }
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
    /// The tracer walks linear label indices and carries the direction back to the previous
    /// pixel (the opposite of the step just taken) instead of recovering it from coordinates.
    fn follow(&mut self, i: i32, j: i32, dr: i32, dc: i32, nbd: i32, stride: i32) {
        let step: [isize; 8] = DIRS.map(|(r, c)| (r * stride + c) as isize);
        let start = (i * stride + j) as usize;
        let at = |p: usize, d: usize| p.wrapping_add_signed(step[d]);
        // 3.1: clockwise from the start neighbour for a non-zero pixel.
        let d0 = dir_of(dr, dc);
        let Some(d1) = (0..8)
            .map(|k| (d0 + 8 - k) % 8)
            .find(|&d| self.labels[at(start, d)] != 0)
        else {
            // An isolated pixel.
            self.labels[start] = -nbd;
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
                if self.labels[at(here, d)] != 0 {
                    break;
                }
                if d == 0 {
                    east_examined_zero = true;
                }
            }
            // 3.4: mark the border pixel.
            if east_examined_zero {
                self.labels[here] = -nbd;
            } else if self.labels[here] == 1 {
                self.labels[here] = nbd;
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
