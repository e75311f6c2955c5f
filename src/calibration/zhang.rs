//! Closed-form initialisation (Zhang, "A flexible new technique for camera calibration",
//! IEEE TPAMI 2000): intrinsics from the homographies of several views of a plane, then each
//! view's pose. Lens distortion is ignored here; the bundle adjustment adds it.

use nalgebra::{DMatrix, Matrix3, Rotation3, Vector3};

/// Pinhole intrinsics without skew.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pinhole {
    /// Focal length in pixels along u.
    pub fx: f64,
    /// Focal length in pixels along v.
    pub fy: f64,
    /// Principal point u.
    pub cx: f64,
    /// Principal point v.
    pub cy: f64,
}

impl Pinhole {
    /// The camera matrix K.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    fn plausible(&self, width: usize, height: usize) -> bool {
        let (w, h) = (width as f64, height as f64);
        let size = w.max(h);
        [self.fx, self.fy, self.cx, self.cy]
            .iter()
            .all(|v| v.is_finite())
            && self.fx > 0.05 * size
            && self.fy > 0.05 * size
            && self.fx < 100.0 * size
            && self.fy < 100.0 * size
            && (self.fx / self.fy - 1.0).abs() < 0.5
            && self.cx > 0.0
            && self.cx < w
            && self.cy > 0.0
            && self.cy < h
    }
}

/// Scales pixel coordinates to about ±1 around the image centre, which conditions the linear
/// systems: returns N with x_normalised = N·x_pixel.
fn normalizer(width: usize, height: usize) -> Matrix3<f64> {
    let s = 2.0 / (width + height) as f64;
    let (cx, cy) = (0.5 * (width as f64 - 1.0), 0.5 * (height as f64 - 1.0));
    Matrix3::new(s, 0.0, -s * cx, 0.0, s, -s * cy, 0.0, 0.0, 1.0)
}

/// Zero-skew intrinsics from at least two plane homographies (board metres → pixels). With
/// `fixed_principal_point`, or when the general solution is not plausible (too few or too similar
/// views), the principal point is the image centre and only the focal lengths are solved (what
/// OpenCV's `initIntrinsicParams2D` does).
pub fn initial_intrinsics(
    homographies: &[Matrix3<f64>],
    width: usize,
    height: usize,
    fixed_principal_point: Option<(f64, f64)>,
) -> Option<Pinhole> {
    if let Some((cx, cy)) = fixed_principal_point {
        return focal_with_principal_point(homographies, cx, cy);
    }
    if homographies.len() >= 3 {
        if let Some(k) = general_zero_skew(homographies, width, height) {
            if k.plausible(width, height) {
                return Some(k);
            }
        }
    }
    let centre = (0.5 * (width as f64 - 1.0), 0.5 * (height as f64 - 1.0));
    focal_with_principal_point(homographies, centre.0, centre.1)
}

/// Zhang's closed form with B12 = 0: five unknowns (B11, B22, B13, B23, B33) of
/// B = K⁻ᵀK⁻¹, two equations per view.
fn general_zero_skew(
    homographies: &[Matrix3<f64>],
    width: usize,
    height: usize,
) -> Option<Pinhole> {
    let n = normalizer(width, height);
    let mut v = DMatrix::<f64>::zeros(2 * homographies.len(), 5);
    for (k, h) in homographies.iter().enumerate() {
        let h = n * h;
        let row = |i: usize, j: usize| {
            let (a, b) = (h.column(i), h.column(j));
            [
                a[0] * b[0],
                a[1] * b[1],
                a[2] * b[0] + a[0] * b[2],
                a[2] * b[1] + a[1] * b[2],
                a[2] * b[2],
            ]
        };
        let (r12, r11, r22) = (row(0, 1), row(0, 0), row(1, 1));
        for c in 0..5 {
            v[(2 * k, c)] = r12[c];
            v[(2 * k + 1, c)] = r11[c] - r22[c];
        }
    }
    let eig = (v.transpose() * &v).symmetric_eigen();
    let (imin, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    let b = eig.eigenvectors.column(imin);
    let (mut b11, mut b22, mut b13, mut b23, mut b33) = (b[0], b[1], b[2], b[3], b[4]);
    if b11 < 0.0 {
        b11 = -b11;
        b22 = -b22;
        b13 = -b13;
        b23 = -b23;
        b33 = -b33;
    }
    if !(b11 > 0.0 && b22 > 0.0) {
        return None;
    }
    let v0 = -b23 / b22;
    let lambda = b33 - b13 * b13 / b11 + v0 * b23;
    if !(lambda > 0.0) {
        return None;
    }
    let k_norm = Pinhole {
        fx: (lambda / b11).sqrt(),
        fy: (lambda / b22).sqrt(),
        cx: -b13 / b11,
        cy: v0,
    };
    // K = N⁻¹ K_normalised.
    let k = n.try_inverse()? * k_norm.matrix();
    Some(Pinhole {
        fx: k[(0, 0)],
        fy: k[(1, 1)],
        cx: k[(0, 2)],
        cy: k[(1, 2)],
    })
}

/// Focal lengths with a known principal point: with K = diag(fx, fy, 1) after moving the
/// principal point to the origin, h1ᵀBh2 = 0 and h1ᵀBh1 = h2ᵀBh2 are linear in 1/fx², 1/fy².
fn focal_with_principal_point(homographies: &[Matrix3<f64>], cx: f64, cy: f64) -> Option<Pinhole> {
    let shift = Matrix3::new(1.0, 0.0, -cx, 0.0, 1.0, -cy, 0.0, 0.0, 1.0);
    let mut ata = nalgebra::Matrix2::<f64>::zeros();
    let mut atb = nalgebra::Vector2::<f64>::zeros();
    for h in homographies {
        let h = shift * h;
        // Scale each homography so the equations weigh alike.
        let h = h / h.column(0).norm().max(h.column(1).norm());
        let (a, b) = (h.column(0), h.column(1));
        let rows = [
            ([a[0] * b[0], a[1] * b[1]], -a[2] * b[2]),
            (
                [a[0] * a[0] - b[0] * b[0], a[1] * a[1] - b[1] * b[1]],
                -(a[2] * a[2] - b[2] * b[2]),
            ),
        ];
        for (r, rhs) in rows {
            let r = nalgebra::Vector2::new(r[0], r[1]);
            ata += r * r.transpose();
            atb += r * rhs;
        }
    }
    let x = ata.try_inverse()? * atb;
    if !(x[0] > 0.0 && x[1] > 0.0) {
        return None;
    }
    Some(Pinhole {
        fx: 1.0 / x[0].sqrt(),
        fy: 1.0 / x[1].sqrt(),
        cx,
        cy,
    })
}

/// A view's pose from its homography: r1 = λK⁻¹h1, r2 = λK⁻¹h2, r3 = r1 × r2, t = λK⁻¹h3, the
/// rotation made orthonormal (closest rotation) and the board put in front of the camera.
pub fn pose_from_homography(
    k: &Pinhole,
    h: &Matrix3<f64>,
) -> Option<(Rotation3<f64>, Vector3<f64>)> {
    let m = k.matrix().try_inverse()? * h;
    let (c1, c2, c3) = (m.column(0), m.column(1), m.column(2));
    let mut lambda = 2.0 / (c1.norm() + c2.norm());
    if !lambda.is_finite() {
        return None;
    }
    if c3[2] * lambda < 0.0 {
        lambda = -lambda;
    }
    let r1 = c1 * lambda;
    let r2 = c2 * lambda;
    let r3 = r1.cross(&r2);
    let r = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = r.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut rot = u * vt;
    if rot.determinant() < 0.0 {
        let mut u = u;
        u.column_mut(2).neg_mut();
        rot = u * vt;
    }
    Some((Rotation3::from_matrix_unchecked(rot), c3 * lambda))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn homography(k: &Pinhole, r: &Rotation3<f64>, t: &Vector3<f64>) -> Matrix3<f64> {
        let m = r.matrix();
        k.matrix() * Matrix3::from_columns(&[m.column(0).into(), m.column(1).into(), *t])
    }

    fn views() -> Vec<(Rotation3<f64>, Vector3<f64>)> {
        vec![
            (
                Rotation3::from_euler_angles(0.3, -0.2, 0.1),
                Vector3::new(-0.1, -0.05, 0.6),
            ),
            (
                Rotation3::from_euler_angles(-0.35, 0.1, 0.5),
                Vector3::new(-0.05, -0.1, 0.7),
            ),
            (
                Rotation3::from_euler_angles(0.1, 0.4, -0.3),
                Vector3::new(-0.12, 0.0, 0.5),
            ),
            (
                Rotation3::from_euler_angles(-0.2, -0.3, 1.2),
                Vector3::new(0.0, -0.08, 0.8),
            ),
        ]
    }

    #[test]
    fn recovers_exact_intrinsics_and_poses() {
        let k = Pinhole {
            fx: 540.0,
            fy: 536.0,
            cx: 330.0,
            cy: 245.0,
        };
        let hs: Vec<Matrix3<f64>> = views().iter().map(|(r, t)| homography(&k, r, t)).collect();
        let got = initial_intrinsics(&hs, 640, 480, None).expect("solution");
        for (a, b) in [
            (got.fx, k.fx),
            (got.fy, k.fy),
            (got.cx, k.cx),
            (got.cy, k.cy),
        ] {
            assert!((a - b).abs() < 1e-6, "{got:?} vs {k:?}");
        }
        for ((r, t), h) in views().iter().zip(&hs) {
            // Homographies are known only up to scale and sign.
            let (rg, tg) = pose_from_homography(&got, &(-3.0 * h)).expect("pose");
            assert!(
                crate::geometry::transform::rotation_angle(&(rg.inverse() * r)) < 1e-9
                    && (tg - t).norm() < 1e-9,
                "{} {}",
                crate::geometry::transform::rotation_angle(&(rg.inverse() * r)),
                (tg - t).norm()
            );
        }
        let fixed = initial_intrinsics(&hs, 640, 480, Some((330.0, 245.0))).expect("focal");
        assert!((fixed.fx - k.fx).abs() < 1e-6 && (fixed.fy - k.fy).abs() < 1e-6);
    }
}
