//! Plane-to-plane homography by the normalised direct linear transform (Hartley & Zisserman,
//! "Multiple View Geometry", algorithm 4.2).

use nalgebra::{Matrix3, SMatrix, SymmetricEigen, Vector2};

/// Similarity that moves the points' centroid to the origin and their mean distance to √2.
fn normalizing_transform(points: &[Vector2<f64>]) -> Option<Matrix3<f64>> {
    let n = points.len() as f64;
    let centroid = points.iter().sum::<Vector2<f64>>() / n;
    let mean_dist = points.iter().map(|p| (p - centroid).norm()).sum::<f64>() / n;
    if !(mean_dist > 1e-15) {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / mean_dist;
    Some(Matrix3::new(
        s,
        0.0,
        -s * centroid.x,
        0.0,
        s,
        -s * centroid.y,
        0.0,
        0.0,
        1.0,
    ))
}

fn apply(t: &Matrix3<f64>, p: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(
        t[(0, 0)] * p.x + t[(0, 1)] * p.y + t[(0, 2)],
        t[(1, 0)] * p.x + t[(1, 1)] * p.y + t[(1, 2)],
    )
}

/// H with dst ~ H·src (homogeneous), from at least 4 point pairs, scaled so that H[2,2] = 1
/// where possible. `None` when the points are degenerate (fewer than 4, three collinear in a
/// 4-point set, coincident) or the inputs differ in length.
pub fn fit_homography(src: &[Vector2<f64>], dst: &[Vector2<f64>]) -> Option<Matrix3<f64>> {
    if src.len() < 4 || src.len() != dst.len() {
        return None;
    }
    let ts = normalizing_transform(src)?;
    let td = normalizing_transform(dst)?;
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for (s, d) in src.iter().zip(dst) {
        let s = apply(&ts, s);
        let d = apply(&td, d);
        let r1 = SMatrix::<f64, 9, 1>::from_column_slice(&[
            -s.x,
            -s.y,
            -1.0,
            0.0,
            0.0,
            0.0,
            d.x * s.x,
            d.x * s.y,
            d.x,
        ]);
        let r2 = SMatrix::<f64, 9, 1>::from_column_slice(&[
            0.0,
            0.0,
            0.0,
            -s.x,
            -s.y,
            -1.0,
            d.y * s.x,
            d.y * s.y,
            d.y,
        ]);
        ata += r1 * r1.transpose() + r2 * r2.transpose();
    }
    let eig = SymmetricEigen::new(ata);
    let mut order: [usize; 9] = std::array::from_fn(|i| i);
    order.sort_unstable_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let largest = eig.eigenvalues[order[8]];
    // A unique solution needs a one-dimensional null space.
    if !(eig.eigenvalues[order[1]] > 1e-10 * largest) {
        return None;
    }
    let h = eig.eigenvectors.column(order[0]);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let hm = td.try_inverse()? * hn * ts;
    let scale = if hm[(2, 2)].abs() > 1e-12 {
        hm[(2, 2)]
    } else {
        hm.norm()
    };
    let hm = hm / scale;
    hm.iter().all(|v| v.is_finite()).then_some(hm)
}

/// Maps a point through a homography; `None` at infinity.
pub fn map_point(h: &Matrix3<f64>, p: &Vector2<f64>) -> Option<Vector2<f64>> {
    let w = h[(2, 0)] * p.x + h[(2, 1)] * p.y + h[(2, 2)];
    if w.abs() < 1e-15 {
        return None;
    }
    Some(Vector2::new(
        (h[(0, 0)] * p.x + h[(0, 1)] * p.y + h[(0, 2)]) / w,
        (h[(1, 0)] * p.x + h[(1, 1)] * p.y + h[(1, 2)]) / w,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_homography() {
        let h = Matrix3::new(1.2, 0.1, 30.0, -0.05, 0.9, 12.0, 1e-3, -2e-3, 1.0);
        let src: Vec<_> = [
            (0.0, 0.0),
            (100.0, 0.0),
            (100.0, 80.0),
            (0.0, 80.0),
            (40.0, 30.0),
        ]
        .iter()
        .map(|&(x, y)| Vector2::new(x, y))
        .collect();
        let dst: Vec<_> = src.iter().map(|p| map_point(&h, p).unwrap()).collect();
        let fit = fit_homography(&src, &dst).unwrap();
        assert!((fit - h).norm() < 1e-9, "{fit}");
        assert!(fit_homography(&src[..3], &dst[..3]).is_none());
    }

    #[test]
    fn collinear_points_are_degenerate() {
        let src: Vec<_> = (0..5)
            .map(|i| Vector2::new(i as f64, 2.0 * i as f64))
            .collect();
        let dst = src.clone();
        assert!(fit_homography(&src, &dst).is_none());
    }
}
