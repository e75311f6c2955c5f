//! Chessboard inner-corner detection on real photos.
//!
//! The black squares of a chessboard touch only at their corners. Thresholded and eroded a little,
//! they come apart into separate dark quadrilaterals, and two of them that touched leave two
//! nearby vertices whose midpoint is an inner corner of the board (the idea of OpenCV's
//! `findChessboardCorners`). The stages:
//! 1. adaptive mean threshold (a window much larger than a square, so uneven light does not
//!    matter), then erosion of the dark regions by 0–3 pixels — the first attempt that gives a
//!    complete board wins;
//! 2. quads: outer borders (Suzuki–Abe), Douglas–Peucker to four vertices, convex, not touching
//!    the image border, contour area close to the quad's;
//! 3. links: a vertex of one quad and a vertex of another of similar size, mutually nearest,
//!    closer than half a side, with the two quads on opposite sides of the meeting point;
//! 4. lattice: a breadth-first walk over the links gives every quad vertex integer board
//!    coordinates (the quad across a shared corner is the point reflection of the current one
//!    through that corner, so vertex k + j maps to 2·L_k − L_{k+j}); lattice points shared by
//!    two quads are inner corners, and they must fill a COLS × ROWS box;
//! 5. order: row by row, rows along the COLS direction, the board's x axis × y axis pointing
//!    away from the camera, starting at the corner whose outer square is black (unique when the
//!    board has an even number of squares on one side, as a 9×6 board has: 10×7 squares);
//! 6. sub-pixel refinement of every corner ([`crate::imgproc::corners`]) with a window sized to
//!    the local square size.

use std::collections::{HashMap, VecDeque};
use std::fmt;
use std::str::FromStr;

use nalgebra::Vector2;

use crate::image::{GrayImage, ImageView};
use crate::imgproc::contours::{polygon_area, Contours};
use crate::imgproc::corners::{refine_corner, SubpixParams};
use crate::imgproc::integral::RowBand;
use crate::imgproc::morphology::erode_square;
use crate::imgproc::polygon::{approx_polygon_closed, normalize_quad};
use crate::imgproc::threshold::{adaptive_threshold_mean, AdaptiveThresholdParams};

/// A chessboard's number of inner corners per row (`cols`) and per column (`rows`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoardSize {
    /// Inner corners along a row.
    pub cols: usize,
    /// Inner corners along a column.
    pub rows: usize,
}

impl BoardSize {
    /// Number of inner corners.
    pub fn corners(&self) -> usize {
        self.cols * self.rows
    }
}

impl fmt::Display for BoardSize {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.cols, self.rows)
    }
}

impl FromStr for BoardSize {
    type Err = String;

    /// Parses `COLSxROWS`, for example `9x6`; both at least 2.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || format!("expected COLSxROWS inner corners such as 9x6, got `{s}`");
        let (c, r) = s.split_once(['x', 'X']).ok_or_else(bad)?;
        let cols: usize = c.trim().parse().map_err(|_| bad())?;
        let rows: usize = r.trim().parse().map_err(|_| bad())?;
        if cols < 2 || rows < 2 {
            return Err(format!(
                "a chessboard needs at least 2x2 inner corners, got `{s}`"
            ));
        }
        if cols * rows > 10_000 {
            return Err(format!("{s} is more inner corners than any chessboard has"));
        }
        Ok(Self { cols, rows })
    }
}

/// Why no board was returned.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BoardMiss {
    /// Nothing that looks like a chessboard.
    NotFound,
    /// A chessboard fragment: part of the board is cut off, covered or too blurred.
    Incomplete {
        /// Inner corners found in the largest fragment.
        found: usize,
        /// Inner corners the board has.
        expected: usize,
    },
    /// A complete board with a different number of corners than asked for.
    OtherSize(BoardSize),
}

impl fmt::Display for BoardMiss {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BoardMiss::NotFound => write!(f, "no chessboard found"),
            BoardMiss::Incomplete { found, expected } => write!(
                f,
                "incomplete chessboard: {found} of {expected} inner corners (cut off, covered or blurred)"
            ),
            BoardMiss::OtherSize(size) => write!(
                f,
                "found a complete {size} board (inner corners), not the size asked for"
            ),
        }
    }
}

/// One dark quadrilateral: vertices clockwise on screen.
#[derive(Clone, Copy, Debug)]
struct Quad {
    corners: [Vector2<f64>; 4],
    centre: Vector2<f64>,
    side: f64,
}

/// A link between vertex `va` of quad `a` and vertex `vb` of quad `b`.
#[derive(Clone, Copy, Debug)]
struct Link {
    a: usize,
    va: usize,
    b: usize,
    vb: usize,
}

/// Detects the inner corners of a chessboard; reuse one value for many images.
#[derive(Debug)]
pub struct ChessboardDetector {
    size: BoardSize,
    band: RowBand,
    binary: GrayImage,
    tmp: GrayImage,
    eroded: GrayImage,
    contours: Contours,
    polygon_stack: Vec<(usize, usize)>,
    polygon: Vec<usize>,
    quads: Vec<Quad>,
    links: Vec<Link>,
}

/// Threshold windows tried, as fractions of the image's longer side.
const WINDOW_RATIOS: [f64; 2] = [0.2, 0.08];
/// Gray levels below the local mean for a pixel to be dark.
const THRESHOLD_OFFSET: f64 = 3.0;
/// Erosion radii tried for each threshold.
const EROSIONS: [usize; 4] = [1, 2, 0, 3];
/// Smallest quad side in pixels.
const MIN_SIDE_PX: f64 = 4.0;

impl ChessboardDetector {
    /// A detector for boards of `size` inner corners.
    pub fn new(size: BoardSize) -> Self {
        Self {
            size,
            band: RowBand::default(),
            binary: GrayImage::new(0, 0),
            tmp: GrayImage::new(0, 0),
            eroded: GrayImage::new(0, 0),
            contours: Contours::default(),
            polygon_stack: Vec::new(),
            polygon: Vec::new(),
            quads: Vec::new(),
            links: Vec::new(),
        }
    }

    /// The board size this detector looks for.
    pub fn size(&self) -> BoardSize {
        self.size
    }

    /// The board's inner corners in pixels, row by row (see the module documentation for the
    /// order), refined to sub-pixel accuracy.
    pub fn detect(&mut self, image: &ImageView<'_, u8>) -> Result<Vec<Vector2<f64>>, BoardMiss> {
        let (w, h) = (image.width(), image.height());
        if w < 16 || h < 16 {
            return Err(BoardMiss::NotFound);
        }
        let mut best_miss = BoardMiss::NotFound;
        // Complete boards of another size, with how many attempts saw each: a spurious quad
        // outside the board can add a row in one attempt, so the size most attempts agree on
        // is the one reported.
        let mut other_sizes: Vec<(BoardSize, usize)> = Vec::new();
        for &ratio in &WINDOW_RATIOS {
            let window = ((w.max(h) as f64 * ratio) as usize).max(15);
            let params = AdaptiveThresholdParams {
                window_px: window,
                offset: THRESHOLD_OFFSET,
            };
            adaptive_threshold_mean(image, &params, &mut self.band, &mut self.binary);
            for &erosion in &EROSIONS {
                erode_square(
                    &self.binary.view(),
                    erosion,
                    &mut self.tmp,
                    &mut self.eroded,
                );
                self.find_quads(w, h);
                self.link_quads(erosion);
                match self.assemble(image) {
                    Ok(corners) => return Ok(corners),
                    Err(BoardMiss::OtherSize(s)) => {
                        match other_sizes.iter_mut().find(|(size, _)| *size == s) {
                            Some((_, n)) => *n += 1,
                            None => other_sizes.push((s, 1)),
                        }
                    }
                    Err(miss) => best_miss = better_miss(best_miss, miss),
                }
            }
        }
        // First seen wins a tie.
        let mut best_other: Option<(BoardSize, usize)> = None;
        for &(size, n) in &other_sizes {
            if best_other.is_none_or(|(_, m)| n > m) {
                best_other = Some((size, n));
            }
        }
        Err(best_other.map_or(best_miss, |(size, _)| BoardMiss::OtherSize(size)))
    }

    fn find_quads(&mut self, w: usize, h: usize) {
        self.quads.clear();
        self.contours.find(&self.eroded.view());
        for i in 0..self.contours.contours.len() {
            let info = self.contours.contours[i];
            if info.is_hole || info.end - info.start < (4.0 * MIN_SIDE_PX) as usize {
                continue;
            }
            let pts = self.contours.points_of(i);
            if pts
                .iter()
                .any(|&(c, r)| c <= 0 || r <= 0 || c >= w as i32 - 1 || r >= h as i32 - 1)
            {
                continue;
            }
            let area = polygon_area(pts);
            for eps_ratio in [0.03, 0.05, 0.08] {
                let eps = (eps_ratio * pts.len() as f64).max(1.0);
                approx_polygon_closed(pts, eps, &mut self.polygon_stack, &mut self.polygon);
                if self.polygon.len() == 4 {
                    break;
                }
            }
            if self.polygon.len() != 4 {
                continue;
            }
            let mut corners = [Vector2::zeros(); 4];
            for (k, &idx) in self.polygon.iter().enumerate() {
                let (c, r) = pts[idx];
                corners[k] = Vector2::new(c as f64, r as f64);
            }
            if !normalize_quad(&mut corners, MIN_SIDE_PX) {
                continue;
            }
            let sides: [f64; 4] =
                std::array::from_fn(|k| (corners[(k + 1) % 4] - corners[k]).norm());
            let (lo, hi) = sides
                .iter()
                .fold((f64::MAX, 0.0f64), |(lo, hi), &s| (lo.min(s), hi.max(s)));
            if hi > 4.0 * lo {
                continue;
            }
            let quad_area =
                0.5 * ((corners[2] - corners[0]).perp(&(corners[3] - corners[1]))).abs();
            // The eroded square's contour has rounded corners: its area is at most the quad's
            // and not much less.
            if !(area > 0.6 * quad_area && area < 1.3 * quad_area) {
                continue;
            }
            let centre = corners.iter().sum::<Vector2<f64>>() / 4.0;
            self.quads.push(Quad {
                corners,
                centre,
                side: sides.iter().sum::<f64>() / 4.0,
            });
        }
    }

    fn link_quads(&mut self, erosion: usize) {
        self.links.clear();
        let n = self.quads.len();
        // Best partner per (quad, vertex): (distance, quad, vertex).
        let mut best: Vec<[(f64, usize, usize); 4]> = vec![[(f64::MAX, usize::MAX, 0); 4]; n];
        let gap = 2.0 * std::f64::consts::SQRT_2 * erosion as f64 + 2.0;
        for a in 0..n {
            for b in (a + 1)..n {
                let (qa, qb) = (&self.quads[a], &self.quads[b]);
                let ratio = qa.side / qb.side;
                if !(0.4..=2.5).contains(&ratio) {
                    continue;
                }
                let reach = 2.0 * (qa.side + qb.side) + 2.0 * gap;
                if (qa.centre - qb.centre).norm_squared() > reach * reach {
                    continue;
                }
                let limit = 0.5 * qa.side.min(qb.side) + gap;
                for va in 0..4 {
                    for vb in 0..4 {
                        let (pa, pb) = (qa.corners[va], qb.corners[vb]);
                        let d = (pa - pb).norm();
                        if d > limit {
                            continue;
                        }
                        // The quads lie on opposite sides of the meeting point, along roughly
                        // one diagonal line.
                        let da = (pa - qa.centre).normalize();
                        let db = (qb.centre - pb).normalize();
                        if da.dot(&db) < 0.5 {
                            continue;
                        }
                        if d < best[a][va].0 {
                            best[a][va] = (d, b, vb);
                        }
                        if d < best[b][vb].0 {
                            best[b][vb] = (d, a, va);
                        }
                    }
                }
            }
        }
        for a in 0..n {
            for va in 0..4 {
                let (_, b, vb) = best[a][va];
                if b == usize::MAX || b < a {
                    continue;
                }
                // Mutual best.
                if best[b][vb].1 == a && best[b][vb].2 == va {
                    self.links.push(Link { a, va, b, vb });
                }
            }
        }
    }

    /// Walks the quad graph and returns the first complete board.
    fn assemble(&self, image: &ImageView<'_, u8>) -> Result<Vec<Vector2<f64>>, BoardMiss> {
        let n = self.quads.len();
        let mut adjacency: Vec<Vec<(usize, usize, usize)>> = vec![Vec::new(); n];
        for l in &self.links {
            adjacency[l.a].push((l.va, l.b, l.vb));
            adjacency[l.b].push((l.vb, l.a, l.va));
        }
        let mut visited = vec![false; n];
        let mut best_miss = BoardMiss::NotFound;
        let mut lattice: Vec<Option<[(i32, i32); 4]>> = vec![None; n];
        for seed in 0..n {
            if visited[seed] || adjacency[seed].is_empty() {
                continue;
            }
            // Breadth-first lattice coordinates for this component.
            let mut members = Vec::new();
            let mut queue = VecDeque::new();
            visited[seed] = true;
            lattice[seed] = Some([(0, 0), (1, 0), (1, 1), (0, 1)]);
            queue.push_back(seed);
            while let Some(q) = queue.pop_front() {
                members.push(q);
                let lq = lattice[q].expect("assigned before queued");
                for &(vq, r, vr) in &adjacency[q] {
                    if visited[r] {
                        continue;
                    }
                    visited[r] = true;
                    let shared = lq[vq];
                    let mut lr = [(0, 0); 4];
                    for j in 0..4 {
                        let src = lq[(vq + j) % 4];
                        lr[(vr + j) % 4] = (2 * shared.0 - src.0, 2 * shared.1 - src.1);
                    }
                    lattice[r] = Some(lr);
                    queue.push_back(r);
                }
            }
            match self.board_from_component(image, &members, &lattice) {
                Ok(corners) => return Ok(corners),
                Err(miss) => best_miss = better_miss(best_miss, miss),
            }
        }
        Err(best_miss)
    }

    fn board_from_component(
        &self,
        image: &ImageView<'_, u8>,
        members: &[usize],
        lattice: &[Option<[(i32, i32); 4]>],
    ) -> Result<Vec<Vector2<f64>>, BoardMiss> {
        // Lattice point → (sum of vertex positions, number of quads).
        let mut points: HashMap<(i32, i32), (Vector2<f64>, usize)> = HashMap::new();
        for &q in members {
            let l = lattice[q].expect("component members have coordinates");
            for (&point, &corner) in l.iter().zip(&self.quads[q].corners) {
                let e = points.entry(point).or_insert((Vector2::zeros(), 0));
                e.0 += corner;
                e.1 += 1;
            }
        }
        // Two quads of a component at one lattice point that are not linked there, or more
        // than two, mean the walk went wrong: not a board.
        if points.values().any(|&(_, count)| count > 2) {
            return Err(BoardMiss::NotFound);
        }
        let inner: Vec<(i32, i32)> = points
            .iter()
            .filter(|(_, &(_, count))| count == 2)
            .map(|(&k, _)| k)
            .collect();
        if inner.len() < 4 {
            return Err(BoardMiss::NotFound);
        }
        let (umin, umax) = inner
            .iter()
            .fold((i32::MAX, i32::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
        let (vmin, vmax) = inner
            .iter()
            .fold((i32::MAX, i32::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
        let du = (umax - umin + 1) as usize;
        let dv = (vmax - vmin + 1) as usize;
        let mut grid = vec![Vector2::zeros(); du * dv];
        let mut filled = 0;
        for v in vmin..=vmax {
            for u in umin..=umax {
                if let Some(&(sum, count)) = points.get(&(u, v)) {
                    grid[(v - vmin) as usize * du + (u - umin) as usize] = sum / count as f64;
                    filled += 1;
                }
            }
        }
        let want = self.size;
        let dims_match = (du, dv) == (want.cols, want.rows) || (du, dv) == (want.rows, want.cols);
        if filled < du * dv || !dims_match {
            if filled == du * dv && du * dv > want.corners() {
                // A complete board, bigger than asked for.
                let (cols, rows) = if du >= dv { (du, dv) } else { (dv, du) };
                let (ac, ar) = (want.cols.max(want.rows), want.cols.min(want.rows));
                if cols >= ac && rows >= ar {
                    // Reported in the orientation the user wrote the size in.
                    let found = if want.cols >= want.rows {
                        BoardSize { cols, rows }
                    } else {
                        BoardSize {
                            cols: rows,
                            rows: cols,
                        }
                    };
                    return Err(BoardMiss::OtherSize(found));
                }
            }
            return Err(BoardMiss::Incomplete {
                found: filled.min(want.corners()),
                expected: want.corners(),
            });
        }
        let ordered = order_corners(&grid, du, dv, umin, vmin, want).ok_or(BoardMiss::NotFound)?;
        refine_all(image, ordered, want)
    }
}

/// Keeps the more informative of two misses: a board of another size, then the largest fragment.
fn better_miss(a: BoardMiss, b: BoardMiss) -> BoardMiss {
    let rank = |m: &BoardMiss| match m {
        BoardMiss::NotFound => (0, 0),
        BoardMiss::Incomplete { found, .. } => (1, *found),
        BoardMiss::OtherSize(s) => (2, s.corners()),
    };
    if rank(&b) > rank(&a) {
        b
    } else {
        a
    }
}

/// A map from board coordinates to lattice coordinates: origin, x step, y step.
type Axes = ((i64, i64), (i64, i64), (i64, i64));

/// Orders a complete du × dv lattice grid (rows of du points, lattice origin (umin, vmin)) as
/// `want.rows` rows of `want.cols` points; see the module documentation for the rule. `None`
/// for a degenerate (collinear) grid.
fn order_corners(
    grid: &[Vector2<f64>],
    du: usize,
    dv: usize,
    umin: i32,
    vmin: i32,
    want: BoardSize,
) -> Option<Vec<Vector2<f64>>> {
    let at = |u: i64, v: i64| grid[v as usize * du + u as usize];
    // Candidate maps board (x, y) → grid (u, v): origin, x step, y step.
    let (mu, mv) = (du as i64 - 1, dv as i64 - 1);
    let mut options: Vec<Axes> = Vec::new();
    for &(o, ex, ey) in &[
        ((0, 0), (1, 0), (0, 1)),
        ((mu, 0), (-1, 0), (0, 1)),
        ((0, mv), (1, 0), (0, -1)),
        ((mu, mv), (-1, 0), (0, -1)),
        ((0, 0), (0, 1), (1, 0)),
        ((mu, 0), (0, 1), (-1, 0)),
        ((0, mv), (0, -1), (1, 0)),
        ((mu, mv), (0, -1), (-1, 0)),
    ] {
        let steps_x = if ex.0 != 0 { du } else { dv };
        let steps_y = if ey.0 != 0 { du } else { dv };
        if (steps_x, steps_y) != (want.cols, want.rows) {
            continue;
        }
        let p = |x: i64, y: i64| at(o.0 + ex.0 * x + ey.0 * y, o.1 + ex.1 * x + ey.1 * y);
        let origin = p(0, 0);
        let ax = p(want.cols as i64 - 1, 0) - origin;
        let ay = p(0, want.rows as i64 - 1) - origin;
        // x × y > 0 on screen (x right, y down): the board's z axis points away from the camera.
        if ax.perp(&ay) <= 0.0 {
            continue;
        }
        options.push((o, ex, ey));
    }
    // The square diagonally outside the origin corner: black when its lattice cell has an even
    // coordinate sum (the walk's seed quad is the black cell (0, 0)).
    let outer_black = |&(o, ex, ey): &Axes| {
        let corner = (umin as i64 + o.0, vmin as i64 + o.1);
        let out = (corner.0 - ex.0 - ey.0, corner.1 - ex.1 - ey.1);
        let cell = (corner.0.min(out.0), corner.1.min(out.1));
        (cell.0 + cell.1).rem_euclid(2) == 0
    };
    let dist_top_left = |&(o, _, _): &Axes| {
        let p = at(o.0, o.1);
        p.x + p.y
    };
    options.sort_by(|a, b| {
        outer_black(b)
            .cmp(&outer_black(a))
            .then(dist_top_left(a).total_cmp(&dist_top_left(b)))
    });
    let &(o, ex, ey) = options.first()?;
    let mut out = Vec::with_capacity(want.corners());
    for y in 0..want.rows as i64 {
        for x in 0..want.cols as i64 {
            out.push(at(o.0 + ex.0 * x + ey.0 * y, o.1 + ex.1 * x + ey.1 * y));
        }
    }
    Some(out)
}

/// Checks each coarse corner against its neighbours: with the four corners of a grid cell,
/// p(x, y) ≈ p(x ± 1, y) + p(x, y ± 1) − p(x ± 1, y ± 1) (exact for an affine view, close for a
/// perspective one). A corner farther than a third of the local spacing from every such
/// prediction (a wrong quad vertex, for example a blurred outer square merged with the paper's
/// edge) is replaced by the mean prediction; refinement then settles it.
fn check_grid(corners: &[Vector2<f64>], cols: usize, rows: usize) -> Vec<Vector2<f64>> {
    let at = |x: i64, y: i64| {
        (x >= 0 && y >= 0 && (x as usize) < cols && (y as usize) < rows)
            .then(|| corners[y as usize * cols + x as usize])
    };
    let mut out = corners.to_vec();
    for y in 0..rows as i64 {
        for x in 0..cols as i64 {
            let p = corners[y as usize * cols + x as usize];
            let mut predictions = [Vector2::zeros(); 4];
            let mut n = 0;
            let mut ok = false;
            for (dx, dy) in [(-1i64, -1i64), (1, -1), (-1, 1), (1, 1)] {
                if let (Some(a), Some(b), Some(c)) =
                    (at(x + dx, y), at(x, y + dy), at(x + dx, y + dy))
                {
                    let q = a + b - c;
                    let spacing = ((a - c).norm()).min((b - c).norm());
                    if (p - q).norm() < spacing / 3.0 {
                        ok = true;
                    }
                    predictions[n] = q;
                    n += 1;
                }
            }
            if !ok && n > 0 {
                out[y as usize * cols + x as usize] =
                    predictions[..n].iter().sum::<Vector2<f64>>() / n as f64;
            }
        }
    }
    out
}

/// Refines every corner with a window of half side 0.3 of its shortest grid neighbour distance
/// (2 to 9 pixels): large enough to average noise, small enough that the board's outline and
/// foreshortened neighbouring squares stay out (OpenCV's 11-pixel default pulls corners of
/// oblique views by pixels).
fn refine_all(
    image: &ImageView<'_, u8>,
    mut corners: Vec<Vector2<f64>>,
    size: BoardSize,
) -> Result<Vec<Vector2<f64>>, BoardMiss> {
    let (cols, rows) = (size.cols, size.rows);
    let coarse = check_grid(&corners, cols, rows);
    for y in 0..rows {
        for x in 0..cols {
            let i = y * cols + x;
            let mut d = f64::MAX;
            for (dx, dy) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if nx >= 0 && ny >= 0 && (nx as usize) < cols && (ny as usize) < rows {
                    d = d.min((coarse[ny as usize * cols + nx as usize] - coarse[i]).norm());
                }
            }
            let half = (0.3 * d).floor().clamp(2.0, 9.0) as usize;
            let params = SubpixParams {
                half_window: half,
                ..SubpixParams::default()
            };
            // Coarse to fine: a wider window first pulls a foreshortened, blurred corner in
            // from the quads' estimate, then the narrow window settles it.
            let wide = SubpixParams {
                half_window: (0.45 * d).floor().clamp(2.0, 11.0) as usize,
                ..params
            };
            let start = refine_corner(image, coarse[i], &wide).unwrap_or(coarse[i]);
            corners[i] = refine_corner(image, start, &params).ok_or(BoardMiss::Incomplete {
                found: i,
                expected: size.corners(),
            })?;
        }
    }
    Ok(corners)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fronto-parallel board of `squares` (cols, rows) squares of `px` pixels, black at the
    /// top-left square, on a white margin, with a smooth light gradient.
    fn board_image(squares: (usize, usize), px: usize, margin: usize) -> GrayImage {
        let (w, h) = (squares.0 * px + 2 * margin, squares.1 * px + 2 * margin);
        GrayImage::from_fn(w, h, |c, r| {
            let light = 0.6 + 0.4 * c as f64 / w as f64;
            let inside = c >= margin && r >= margin && c < w - margin && r < h - margin;
            let black = inside && ((c - margin) / px + (r - margin) / px).is_multiple_of(2);
            ((if black { 30.0 } else { 220.0 }) * light) as u8
        })
    }

    #[test]
    fn parses_board_sizes() {
        assert_eq!(
            "9x6".parse::<BoardSize>(),
            Ok(BoardSize { cols: 9, rows: 6 })
        );
        assert!("9".parse::<BoardSize>().is_err());
        assert!("1x6".parse::<BoardSize>().is_err());
        assert!("ax6".parse::<BoardSize>().is_err());
    }

    #[test]
    fn finds_and_orders_a_synthetic_board() {
        let img = board_image((10, 7), 20, 30);
        let mut det = ChessboardDetector::new(BoardSize { cols: 9, rows: 6 });
        let corners = det.detect(&img.view()).expect("board found");
        assert_eq!(corners.len(), 54);
        // Inner corners at margin + k·px − ½ (pixel centres at integers, edges between pixels).
        for (i, c) in corners.iter().enumerate() {
            let (x, y) = (i % 9, i / 9);
            let want = Vector2::new(
                30.0 + 20.0 * (x + 1) as f64 - 0.5,
                30.0 + 20.0 * (y + 1) as f64 - 0.5,
            );
            assert!((c - want).norm() < 0.05, "corner {i}: {c:?} vs {want:?}");
        }
    }

    #[test]
    fn order_starts_at_the_black_outer_square_whatever_the_rotation() {
        // Rotating the image by 180° swaps which end has the black corner squares; the first
        // corner must follow the board, not the image.
        let img = board_image((10, 7), 18, 25);
        let rot = GrayImage::from_fn(img.width(), img.height(), |c, r| {
            img.view().at(img.width() - 1 - c, img.height() - 1 - r)
        });
        let mut det = ChessboardDetector::new(BoardSize { cols: 9, rows: 6 });
        let a = det.detect(&img.view()).expect("board");
        let b = det.detect(&rot.view()).expect("rotated board");
        let (w, h) = (img.width() as f64 - 1.0, img.height() as f64 - 1.0);
        for (p, q) in a.iter().zip(&b) {
            let q_back = Vector2::new(w - q.x, h - q.y);
            assert!((p - q_back).norm() < 0.05, "{p:?} vs {q_back:?}");
        }
    }

    #[test]
    fn reports_a_wrong_size_and_a_cut_board() {
        let img = board_image((10, 7), 20, 30);
        let mut det = ChessboardDetector::new(BoardSize { cols: 7, rows: 6 });
        assert_eq!(
            det.detect(&img.view()),
            Err(BoardMiss::OtherSize(BoardSize { cols: 9, rows: 6 }))
        );
        // Cut the right part of the board off.
        let cut = img
            .view()
            .roi(0, 0, 150, img.height())
            .expect("roi")
            .to_image();
        let mut det = ChessboardDetector::new(BoardSize { cols: 9, rows: 6 });
        assert!(matches!(
            det.detect(&cut.view()),
            Err(BoardMiss::Incomplete { .. })
        ));
        let blank = GrayImage::filled(200, 150, 128);
        assert_eq!(det.detect(&blank.view()), Err(BoardMiss::NotFound));
    }

    #[test]
    fn never_panics_on_noise_tiny_images_or_endless_checkers() {
        let mut rng = crate::random::SplitMix64::new(11);
        let mut det = ChessboardDetector::new(BoardSize { cols: 4, rows: 3 });
        for (w, h) in [(0, 0), (1, 1), (15, 40), (16, 16), (97, 61), (320, 240)] {
            let noise = GrayImage::from_fn(w, h, |_, _| (rng.uniform() * 255.0) as u8);
            let _ = det.detect(&noise.view());
        }
        // A checker pattern that fills the image: no outline, every board cut by the border.
        let endless = GrayImage::from_fn(300, 200, |c, r| {
            if (c / 17 + r / 17).is_multiple_of(2) {
                30
            } else {
                220
            }
        });
        assert!(det.detect(&endless.view()).is_err());
    }
}
