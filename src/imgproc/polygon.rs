//! Polygon approximation of closed contours (Ramer 1972; Douglas & Peucker 1973).

use nalgebra::Vector2;

/// Approximates a closed contour by a polygon whose edges stay within `epsilon_px` of the
/// contour. Vertices are contour points, in contour order, written to `out` (cleared first).
/// `stack` is a reused work buffer.
pub fn approx_polygon_closed(
    points: &[(i32, i32)],
    epsilon_px: f64,
    stack: &mut Vec<(usize, usize)>,
    out: &mut Vec<usize>,
) {
    out.clear();
    let n = points.len();
    if n < 3 {
        out.extend(0..n);
        return;
    }
    // Split the loop at the point farthest from the first, then at the point farthest from that.
    let far = |from: usize| {
        let (x0, y0) = points[from];
        (0..n)
            .max_by_key(|&k| {
                let (x, y) = points[k];
                let (dx, dy) = ((x - x0) as i64, (y - y0) as i64);
                dx * dx + dy * dy
            })
            .unwrap_or(0)
    };
    let a = far(0);
    let b = far(a);
    if a == b {
        out.push(a);
        return;
    }
    let (a, b) = (a.min(b), a.max(b));
    out.push(a);
    simplify_chain(points, a, b, epsilon_px, stack, out);
    out.push(b);
    simplify_chain(points, b, a + n, epsilon_px, stack, out);
    drop_flat_vertices(points, epsilon_px, out);
}

/// Removes vertices that lie within `epsilon_px` of the line through their neighbours.
/// Douglas–Peucker never revisits a split point, so a point that was farthest from the first
/// chord can survive although it sits on a straight side; this pass removes it.
fn drop_flat_vertices(points: &[(i32, i32)], epsilon_px: f64, out: &mut Vec<usize>) {
    let p = |k: usize| (points[k].0 as f64, points[k].1 as f64);
    let mut changed = true;
    while changed && out.len() > 3 {
        changed = false;
        let m = out.len();
        let mut best = (f64::INFINITY, 0);
        for i in 0..m {
            let (x0, y0) = p(out[(i + m - 1) % m]);
            let (x, y) = p(out[i]);
            let (x1, y1) = p(out[(i + 1) % m]);
            let (dx, dy) = (x1 - x0, y1 - y0);
            let len = (dx * dx + dy * dy).sqrt();
            let d = if len > 0.0 {
                ((x - x0) * dy - (y - y0) * dx).abs() / len
            } else {
                0.0
            };
            if d < best.0 {
                best = (d, i);
            }
        }
        if best.0 <= epsilon_px {
            out.remove(best.1);
            changed = true;
        }
    }
}

/// Adds to `out` the kept interior vertices of the chain from index `first` to `last` (indices
/// taken modulo the contour length), in order.
fn simplify_chain(
    points: &[(i32, i32)],
    first: usize,
    last: usize,
    epsilon_px: f64,
    stack: &mut Vec<(usize, usize)>,
    out: &mut Vec<usize>,
) {
    let n = points.len();
    let p = |k: usize| {
        let (x, y) = points[k % n];
        (x as f64, y as f64)
    };
    let begin = out.len();
    stack.clear();
    stack.push((first, last));
    while let Some((s, e)) = stack.pop() {
        if e <= s + 1 {
            continue;
        }
        let (x0, y0) = p(s);
        let (x1, y1) = p(e);
        let (dx, dy) = (x1 - x0, y1 - y0);
        let len = (dx * dx + dy * dy).sqrt();
        let mut best = (0.0, s);
        for k in s + 1..e {
            let (x, y) = p(k);
            let d = if len > 0.0 {
                ((x - x0) * dy - (y - y0) * dx).abs() / len
            } else {
                ((x - x0).powi(2) + (y - y0).powi(2)).sqrt()
            };
            if d > best.0 {
                best = (d, k);
            }
        }
        if best.0 > epsilon_px {
            out.push(best.1 % n);
            stack.push((best.1, e));
            stack.push((s, best.1));
        }
    }
    // Kept vertices were pushed depth-first; sort this chain's share into contour order.
    let key = |k: usize| if k < first % n { k + n } else { k };
    // (Distinct indices: an unstable sort gives the same order, without a buffer.)
    out[begin..].sort_unstable_by_key(|&k| key(k));
}

/// Convex, clockwise-on-screen corners with every side at least `min_side`; reorders in place.
pub fn normalize_quad(c: &mut [Vector2<f64>; 4], min_side: f64) -> bool {
    let cross = |o: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>| {
        let (u, v) = (a - o, b - o);
        u.x * v.y - u.y * v.x
    };
    let mut signs = [0.0; 4];
    for k in 0..4 {
        signs[k] = cross(c[k], c[(k + 1) % 4], c[(k + 2) % 4]);
    }
    let all_pos = signs.iter().all(|&s| s > 0.0);
    let all_neg = signs.iter().all(|&s| s < 0.0);
    if !(all_pos || all_neg) {
        return false;
    }
    if all_neg {
        c.swap(1, 3);
    }
    (0..4).all(|k| (c[(k + 1) % 4] - c[k]).norm() >= min_side)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_outline_gives_four_corners() {
        let mut pts = Vec::new();
        for x in 0..10 {
            pts.push((x, 0));
        }
        for y in 0..10 {
            pts.push((10, y));
        }
        for x in (1..=10).rev() {
            pts.push((x, 10));
        }
        for y in (1..=10).rev() {
            pts.push((0, y));
        }
        let mut stack = Vec::new();
        let mut out = Vec::new();
        approx_polygon_closed(&pts, 1.0, &mut stack, &mut out);
        let mut corners: Vec<_> = out.iter().map(|&k| pts[k]).collect();
        corners.sort();
        assert_eq!(corners, vec![(0, 0), (0, 10), (10, 0), (10, 10)]);
        // Contour order is kept.
        assert!(out.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn split_point_on_a_straight_side_is_dropped() {
        // A quadrilateral whose right side bulges by one pixel at the point that is farthest
        // from the first chord: Douglas-Peucker alone keeps it as a fifth vertex.
        let corners: [(i32, i32); 5] = [(0, 0), (0, 100), (80, 100), (85, 60), (90, 0)];
        let mut pts = Vec::new();
        for k in 0..corners.len() {
            let (x0, y0) = corners[k];
            let (x1, y1) = corners[(k + 1) % corners.len()];
            let steps = (x1 - x0).abs().max((y1 - y0).abs());
            for s in 0..steps {
                pts.push((x0 + (x1 - x0) * s / steps, y0 + (y1 - y0) * s / steps));
            }
        }
        let mut stack = Vec::new();
        let mut out = Vec::new();
        approx_polygon_closed(&pts, 6.0, &mut stack, &mut out);
        assert_eq!(
            out.len(),
            4,
            "{:?}",
            out.iter().map(|&k| pts[k]).collect::<Vec<_>>()
        );
        // The clean-up on its own: the vertex at (85, 60) is 1 px off the side (80,100)-(90,0).
        let at = |q: (i32, i32)| pts.iter().position(|&p| p == q).unwrap();
        let mut verts: Vec<usize> = corners.iter().map(|&c| at(c)).collect();
        drop_flat_vertices(&pts, 2.0, &mut verts);
        assert_eq!(verts.len(), 4);
        assert!(!verts.contains(&at((85, 60))));
    }
}
