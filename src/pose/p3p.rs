//! The minimal perspective-three-point solver.
//!
//! Grunert's formulation as written by Haralick, Lee, Ottenberg & Nölle ("Review and analysis of
//! solutions of the three point perspective pose estimation problem", IJCV 1994, section 2.1):
//! with the distances s₁, s₂, s₃ from the camera centre to the three points, u = s₂/s₁ and
//! v = s₃/s₁, the law of cosines on the three triangles reduces to a quartic in v. Each real
//! positive root gives u, then s₁, the points in camera coordinates, and the rigid transform by
//! absolute orientation (Kabsch/Horn, an SVD). Up to four solutions; a fourth point, or RANSAC,
//! picks one. Roots are found as eigenvalues of the companion matrix and polished by Newton.

use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3};

use crate::geometry::MarkerToCamera;

/// Real roots of a₄v⁴ + a₃v³ + a₂v² + a₁v + a₀.
pub(crate) fn real_quartic_roots(c: [f64; 5]) -> Vec<f64> {
    let [a4, a3, a2, a1, a0] = c;
    let scale = c.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if !(scale > 0.0) || !scale.is_finite() {
        return Vec::new();
    }
    if a4.abs() < 1e-14 * scale {
        return Vec::new();
    }
    let (b3, b2, b1, b0) = (a3 / a4, a2 / a4, a1 / a4, a0 / a4);
    let companion = Matrix4::new(
        -b3, -b2, -b1, -b0, //
        1.0, 0.0, 0.0, 0.0, //
        0.0, 1.0, 0.0, 0.0, //
        0.0, 0.0, 1.0, 0.0,
    );
    let f = |v: f64| (((a4 * v + a3) * v + a2) * v + a1) * v + a0;
    let df = |v: f64| ((4.0 * a4 * v + 3.0 * a3) * v + 2.0 * a2) * v + a1;
    let mut roots = Vec::with_capacity(4);
    for z in companion.complex_eigenvalues().iter() {
        if z.im.abs() > 1e-4 * (1.0 + z.re.abs()) {
            continue;
        }
        let mut v = z.re;
        for _ in 0..8 {
            let d = df(v);
            if d.abs() < 1e-300 {
                break;
            }
            let step = f(v) / d;
            v -= step;
            if step.abs() < 1e-15 * (1.0 + v.abs()) {
                break;
            }
        }
        if v.is_finite() {
            roots.push(v);
        }
    }
    roots
}

/// The rigid transform Q ≈ R·P + t from three or more point pairs (Kabsch).
pub(crate) fn absolute_orientation(
    p: &[Vector3<f64>],
    q: &[Vector3<f64>],
) -> Option<MarkerToCamera> {
    let n = p.len() as f64;
    let pc = p.iter().sum::<Vector3<f64>>() / n;
    let qc = q.iter().sum::<Vector3<f64>>() / n;
    let mut h = Matrix3::zeros();
    for (a, b) in p.iter().zip(q) {
        h += (a - pc) * (b - qc).transpose();
    }
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let v = vt.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let r = v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    let rotation = Rotation3::from_matrix_unchecked(r);
    let translation = qc - rotation * pc;
    r.iter()
        .chain(translation.iter())
        .all(|x| x.is_finite())
        .then_some(MarkerToCamera {
            rotation,
            translation,
        })
}

/// All poses that map the three marker points onto the three viewing rays (any length; they are
/// normalised here). Empty for degenerate input (collinear points, parallel rays).
pub fn solve_p3p(points_m: &[Vector3<f64>; 3], rays: &[Vector3<f64>; 3]) -> Vec<MarkerToCamera> {
    let Some(j) = rays
        .iter()
        .map(|r| r.try_normalize(1e-15))
        .collect::<Option<Vec<_>>>()
    else {
        return Vec::new();
    };
    let [p1, p2, p3] = points_m;
    if (p2 - p1).cross(&(p3 - p1)).norm() < 1e-12 {
        return Vec::new();
    }
    let a2 = (p2 - p3).norm_squared();
    let b2 = (p1 - p3).norm_squared();
    let c2 = (p1 - p2).norm_squared();
    let ca = j[1].dot(&j[2]);
    let cb = j[0].dot(&j[2]);
    let cg = j[0].dot(&j[1]);

    let amc = (a2 - c2) / b2; // (a² − c²)/b²
    let apc = (a2 + c2) / b2; // (a² + c²)/b²
    let a4 = (amc - 1.0).powi(2) - 4.0 * c2 / b2 * ca * ca;
    let a3 = 4.0 * (amc * (1.0 - amc) * cb - (1.0 - apc) * ca * cg + 2.0 * c2 / b2 * ca * ca * cb);
    let a2c = 2.0
        * (amc * amc - 1.0 + 2.0 * amc * amc * cb * cb + 2.0 * (b2 - c2) / b2 * ca * ca
            - 4.0 * apc * ca * cb * cg
            + 2.0 * (b2 - a2) / b2 * cg * cg);
    let a1 = 4.0 * (-amc * (1.0 + amc) * cb + 2.0 * a2 / b2 * cg * cg * cb - (1.0 - apc) * ca * cg);
    let a0 = (1.0 + amc).powi(2) - 4.0 * a2 / b2 * cg * cg;

    let mut out = Vec::with_capacity(4);
    for v in real_quartic_roots([a4, a3, a2c, a1, a0]) {
        if v <= 0.0 {
            continue;
        }
        let den = 2.0 * (cg - v * ca);
        if den.abs() < 1e-14 {
            continue;
        }
        let u = ((-1.0 + amc) * v * v - 2.0 * amc * cb * v + 1.0 + amc) / den;
        if u <= 0.0 {
            continue;
        }
        let s1_sq = b2 / (1.0 + v * v - 2.0 * v * cb);
        if !(s1_sq > 0.0) {
            continue;
        }
        let s1 = s1_sq.sqrt();
        let q = [j[0] * s1, j[1] * (u * s1), j[2] * (v * s1)];
        // The quartic loses one equation; check that the third side still fits.
        let c_fit = (q[0] - q[1]).norm_squared();
        if (c_fit - c2).abs() > 1e-6 * c2 {
            continue;
        }
        if let Some(pose) = absolute_orientation(&[*p1, *p2, *p3], &q) {
            out.push(pose);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::test_support::pose;
    use nalgebra::Vector2;

    #[test]
    fn quartic_roots_of_a_known_polynomial() {
        // (v − 1)(v − 2)(v + 3)(v − 0.5) = v⁴ − 0.5v³ − 7v² + 9.5v − 3
        let mut r = real_quartic_roots([1.0, -0.5, -7.0, 9.5, -3.0]);
        r.sort_by(f64::total_cmp);
        let want = [-3.0, 0.5, 1.0, 2.0];
        assert_eq!(r.len(), 4);
        for (a, b) in r.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "{r:?}");
        }
    }

    #[test]
    fn p3p_contains_the_true_pose() {
        let pts = [
            Vector3::new(-0.3, 0.2, 0.0),
            Vector3::new(0.4, 0.25, 0.05),
            Vector3::new(0.1, -0.35, -0.1),
        ];
        let mut worst: f64 = 0.0;
        for k in 0..40 {
            let truth = pose(
                1.0 + k as f64 * 0.2,
                (k * 7 % 60) as f64,
                k as f64 * 31.0,
                Vector2::new(0.1, -0.05),
            );
            let rays = pts.map(|p| truth.apply(&p));
            let sols = solve_p3p(&pts, &rays);
            assert!(
                !sols.is_empty() && sols.len() <= 4,
                "case {k}: {}",
                sols.len()
            );
            let best = sols
                .iter()
                .map(|s| (s.translation - truth.translation).norm() + s.rotation_error(&truth))
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(best);
        }
        assert!(worst < 1e-7, "worst {worst}");
    }

    #[test]
    fn collinear_points_give_nothing() {
        let pts = [Vector3::zeros(), Vector3::x(), Vector3::x() * 2.0];
        assert!(solve_p3p(&pts, &[Vector3::z(), Vector3::z(), Vector3::z()]).is_empty());
    }
}
