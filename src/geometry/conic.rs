//! Conics and ellipses in the image plane, and the direct least-squares ellipse fit.
//!
//! A conic is A x² + B xy + C y² + D x + E y + F = 0, stored as the symmetric matrix
//! Q = [[A, B/2, D/2], [B/2, C, E/2], [D/2, E/2, F]] so that pᵀQp = 0 for p = (x, y, 1).
//!
//! The fit is Fitzgibbon, Pilu & Fisher's ("Direct least square fitting of ellipses", PAMI
//! 1999) in the numerically stable form of Halíř & Flusser (1998): minimise the algebraic
//! distance under the constraint 4AC − B² = 1, which always returns an ellipse. Points are
//! centred and scaled first.

use nalgebra::{Matrix3, Vector2, Vector3};

use super::{Camera, MarkerToCamera};

/// A conic pᵀQp = 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Conic {
    /// The symmetric 3×3 matrix.
    pub q: Matrix3<f64>,
}

/// An ellipse by centre, semi-axes and the angle of the first axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ellipse {
    /// Centre.
    pub center: Vector2<f64>,
    /// Semi-axis along `angle` (the major one when it comes from [`Conic::ellipse`]).
    pub a: f64,
    /// Semi-axis perpendicular to `angle`.
    pub b: f64,
    /// Angle of the `a` axis from +x, radians.
    pub angle: f64,
}

impl Ellipse {
    /// Area π·a·b.
    pub fn area(&self) -> f64 {
        std::f64::consts::PI * self.a * self.b
    }

    /// Mean radius √(ab).
    pub fn mean_radius(&self) -> f64 {
        (self.a * self.b).sqrt()
    }

    /// Half the width and half the height of the axis-aligned bounding box.
    pub fn half_extents(&self) -> (f64, f64) {
        let (s, c) = self.angle.sin_cos();
        (
            ((self.a * c).powi(2) + (self.b * s).powi(2)).sqrt(),
            ((self.a * s).powi(2) + (self.b * c).powi(2)).sqrt(),
        )
    }

    /// The point at parameter t: centre + R(angle)·(a cos t, b sin t).
    pub fn point(&self, t: f64) -> Vector2<f64> {
        let (s, c) = self.angle.sin_cos();
        let (x, y) = (self.a * t.cos(), self.b * t.sin());
        self.center + Vector2::new(c * x - s * y, s * x + c * y)
    }

    /// Maps a point into the ellipse's unit-circle frame: the ellipse becomes the unit circle.
    pub fn to_unit(&self, p: &Vector2<f64>) -> Vector2<f64> {
        let (s, c) = self.angle.sin_cos();
        let d = p - self.center;
        Vector2::new((c * d.x + s * d.y) / self.a, (-s * d.x + c * d.y) / self.b)
    }

    /// Inverse of [`Self::to_unit`].
    pub fn from_unit(&self, q: &Vector2<f64>) -> Vector2<f64> {
        let (s, c) = self.angle.sin_cos();
        let (x, y) = (q.x * self.a, q.y * self.b);
        self.center + Vector2::new(c * x - s * y, s * x + c * y)
    }

    /// The conic of this ellipse.
    pub fn conic(&self) -> Conic {
        let (s, c) = self.angle.sin_cos();
        let (ia2, ib2) = (1.0 / (self.a * self.a), 1.0 / (self.b * self.b));
        let a = c * c * ia2 + s * s * ib2;
        let b = 2.0 * c * s * (ia2 - ib2);
        let cc = s * s * ia2 + c * c * ib2;
        let (x0, y0) = (self.center.x, self.center.y);
        let d = -2.0 * a * x0 - b * y0;
        let e = -b * x0 - 2.0 * cc * y0;
        let f = a * x0 * x0 + b * x0 * y0 + cc * y0 * y0 - 1.0;
        Conic::from_coefficients([a, b, cc, d, e, f])
    }
}

impl Conic {
    /// From A, B, C, D, E, F.
    pub fn from_coefficients(k: [f64; 6]) -> Self {
        let [a, b, c, d, e, f] = k;
        Self {
            q: Matrix3::new(
                a,
                b / 2.0,
                d / 2.0,
                b / 2.0,
                c,
                e / 2.0,
                d / 2.0,
                e / 2.0,
                f,
            ),
        }
    }

    /// The ellipse (major semi-axis first), or `None` when the conic is not a real ellipse.
    pub fn ellipse(&self) -> Option<Ellipse> {
        let q = &self.q;
        let (a, b, c) = (q[(0, 0)], 2.0 * q[(0, 1)], q[(1, 1)]);
        let (d, e, f) = (2.0 * q[(0, 2)], 2.0 * q[(1, 2)], q[(2, 2)]);
        let disc = b * b - 4.0 * a * c;
        if !(disc < 0.0) {
            return None;
        }
        let x0 = (2.0 * c * d - b * e) / disc;
        let y0 = (2.0 * a * e - b * d) / disc;
        // Value of the conic at the centre; the ellipse is {p : (p−c)ᵀM(p−c) = −f0}.
        let f0 = a * x0 * x0 + b * x0 * y0 + c * y0 * y0 + d * x0 + e * y0 + f;
        let m = nalgebra::Matrix2::new(a, b / 2.0, b / 2.0, c);
        let eig = nalgebra::SymmetricEigen::new(m);
        let (l1, l2) = (eig.eigenvalues[0], eig.eigenvalues[1]);
        let r1 = -f0 / l1;
        let r2 = -f0 / l2;
        if !(r1 > 0.0 && r2 > 0.0) {
            return None;
        }
        // The major axis first: a ≥ b, `angle` along it.
        let (major, ra, rb) = if r1 >= r2 { (0, r1, r2) } else { (1, r2, r1) };
        let v = eig.eigenvectors.column(major);
        let out = Ellipse {
            center: Vector2::new(x0, y0),
            a: ra.sqrt(),
            b: rb.sqrt(),
            angle: v.y.atan2(v.x),
        };
        [out.center.x, out.center.y, out.a, out.b, out.angle]
            .iter()
            .all(|x| x.is_finite())
            .then_some(out)
    }

    /// Sampson's first-order distance of a point to the conic, pixels.
    pub fn sampson_distance(&self, p: &Vector2<f64>) -> f64 {
        let x = Vector3::new(p.x, p.y, 1.0);
        let qx = self.q * x;
        let value = x.dot(&qx);
        let grad = 2.0 * Vector2::new(qx.x, qx.y);
        let g = grad.norm();
        if g > 0.0 {
            value.abs() / g
        } else {
            f64::INFINITY
        }
    }
}

/// The image of the common centre of two concentric circles, from the image conics of the two
/// circles (`None` when they are degenerate or not the images of concentric circles).
///
/// In the circles' plane the conics are diag(1, 1, −r₁²) and diag(1, 1, −r₂²), so Q₁⁻¹Q₂ =
/// diag(1, 1, r₂²/r₁²): a double eigenvalue and a simple one whose eigenvector (0, 0, 1) is the
/// centre. A homography H maps each conic to H⁻ᵀQH⁻¹, hence Q₁⁻¹Q₂ to H(Q₁⁻¹Q₂)H⁻¹: the image of
/// the centre is the image conics' eigenvector for the simple eigenvalue. Unlike the centre of
/// either ellipse it needs no pose, and it is exact under any perspective.
pub fn concentric_centre(a: &Conic, b: &Conic) -> Option<Vector2<f64>> {
    // Condition: the first ellipse's centre at the origin and its mean radius 1.
    let e = a.ellipse()?;
    let s = e.mean_radius();
    if !(s > 0.0) {
        return None;
    }
    let h = Matrix3::new(s, 0.0, e.center.x, 0.0, s, e.center.y, 0.0, 0.0, 1.0);
    let qa = h.transpose() * a.q * h;
    let qb = h.transpose() * b.q * h;
    let m = qa.try_inverse()? * qb;
    let eig = m.complex_eigenvalues();
    if eig.iter().any(|l| l.im.abs() > 1e-6 * (1.0 + l.re.abs())) {
        return None;
    }
    let l = [eig[0].re, eig[1].re, eig[2].re];
    // The simple eigenvalue: the one farthest from its nearest neighbour.
    let isolation = |i: usize| {
        (0..3)
            .filter(|&j| j != i)
            .map(|j| (l[i] - l[j]).abs())
            .fold(f64::INFINITY, f64::min)
    };
    let simple = (0..3).max_by(|&i, &j| isolation(i).total_cmp(&isolation(j)))?;
    let v = h * eigenvector(&m, l[simple])?;
    (v.z.abs() > 1e-12).then(|| Vector2::new(v.x / v.z, v.y / v.z))
}

/// The real eigenvalues of a 3×3 matrix (the first `count` of the array), from its
/// characteristic cubic in closed form, each polished by Newton steps. A fixed-size solve for
/// the ellipse fit, run on every contour of a frame: a general eigensolver (Schur) cost more
/// than the fit's sums.
fn real_eigenvalues(m: &Matrix3<f64>) -> ([f64; 3], usize) {
    // λ³ + a·λ² + b·λ + c = 0.
    let a = -m.trace();
    let b = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)] + m[(0, 0)] * m[(2, 2)]
        - m[(0, 2)] * m[(2, 0)]
        + m[(1, 1)] * m[(2, 2)]
        - m[(1, 2)] * m[(2, 1)];
    let c = -m.determinant();
    let poly = |l: f64| ((l + a) * l + b) * l + c;
    let slope = |l: f64| (3.0 * l + 2.0 * a) * l + b;
    // λ = t − a/3: t³ + p·t + q = 0.
    let p = b - a * a / 3.0;
    let q = 2.0 * a * a * a / 27.0 - a * b / 3.0 + c;
    let disc = q * q / 4.0 + p * p * p / 27.0;
    let mut roots = [0.0; 3];
    let count = if disc > 0.0 {
        let sq = disc.sqrt();
        roots[0] = (-q / 2.0 + sq).cbrt() + (-q / 2.0 - sq).cbrt() - a / 3.0;
        1
    } else if p < 0.0 {
        let r = 2.0 * (-p / 3.0).sqrt();
        let phi = (3.0 * q / (p * r)).clamp(-1.0, 1.0).acos() / 3.0;
        for (k, root) in roots.iter_mut().enumerate() {
            *root = r * (phi - 2.0 * std::f64::consts::PI * k as f64 / 3.0).cos() - a / 3.0;
        }
        3
    } else {
        // p = q = 0: a triple root.
        roots[0] = -a / 3.0;
        1
    };
    for root in &mut roots[..count] {
        for _ in 0..2 {
            let d = slope(*root);
            if d.abs() > 1e-300 {
                let next = *root - poly(*root) / d;
                if next.is_finite() {
                    *root = next;
                }
            }
        }
    }
    (roots, count)
}

/// Real eigenvector of a 3×3 matrix for eigenvalue `l` (cross product of two rows of M − lI).
fn eigenvector(m: &Matrix3<f64>, l: f64) -> Option<Vector3<f64>> {
    let a = m - Matrix3::identity() * l;
    let rows = [
        a.row(0).transpose(),
        a.row(1).transpose(),
        a.row(2).transpose(),
    ];
    let mut best = Vector3::zeros();
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        let v = rows[i].cross(&rows[j]);
        if v.norm() > best.norm() {
            best = v;
        }
    }
    best.try_normalize(1e-300)
}

/// [`fit_ellipse`], then again without the points farther from the first fit than three times
/// the median distance (and `floor`): an occluder's or a shadow's edge that an edge search
/// caught. Distances are Sampson's times `scale` (the pixels per unit of the points, 1 for
/// pixels). `None` when fewer than `min_points` are given or left, or a fit fails; `points`
/// keeps the points fitted, `distances` is a work list.
pub fn fit_ellipse_trimmed(
    points: &mut Vec<Vector2<f64>>,
    distances: &mut Vec<f64>,
    scale: f64,
    floor: f64,
    min_points: usize,
) -> Option<Conic> {
    if points.len() < min_points {
        return None;
    }
    let conic = fit_ellipse(points)?;
    distances.clear();
    distances.extend(points.iter().map(|p| conic.sampson_distance(p) * scale));
    let mid = distances.len() / 2;
    let (_, median, _) = distances.select_nth_unstable_by(mid, f64::total_cmp);
    if !median.is_finite() {
        return None;
    }
    let limit = (3.0 * *median).max(floor);
    let before = points.len();
    points.retain(|p| conic.sampson_distance(p) * scale <= limit);
    if points.len() == before {
        return Some(conic);
    }
    if points.len() < min_points {
        return None;
    }
    fit_ellipse(points)
}

/// The direct least-squares ellipse through points (at least 6, for a meaningful fit);
/// `None` for degenerate sets (collinear, coincident).
pub fn fit_ellipse(points: &[Vector2<f64>]) -> Option<Conic> {
    let n = points.len();
    if n < 5 {
        return None;
    }
    let mean = points.iter().sum::<Vector2<f64>>() / n as f64;
    let scale = (points
        .iter()
        .map(|p| (p - mean).norm_squared())
        .sum::<f64>()
        / n as f64)
        .sqrt();
    if !(scale > 1e-12) {
        return None;
    }
    let inv = 1.0 / scale;
    // Scatter matrices of D1 = [x², xy, y²] and D2 = [x, y, 1].
    let (mut s1, mut s2, mut s3) = (
        Matrix3::<f64>::zeros(),
        Matrix3::<f64>::zeros(),
        Matrix3::<f64>::zeros(),
    );
    for p in points {
        let (x, y) = ((p.x - mean.x) * inv, (p.y - mean.y) * inv);
        let d1 = Vector3::new(x * x, x * y, y * y);
        let d2 = Vector3::new(x, y, 1.0);
        s1 += d1 * d1.transpose();
        s2 += d1 * d2.transpose();
        s3 += d2 * d2.transpose();
    }
    let t = -(s3.try_inverse()? * s2.transpose());
    let m = s1 + s2 * t;
    // Premultiply by C1⁻¹ for the constraint 4AC − B² = 1.
    let m = Matrix3::new(
        m[(2, 0)] / 2.0,
        m[(2, 1)] / 2.0,
        m[(2, 2)] / 2.0,
        -m[(1, 0)],
        -m[(1, 1)],
        -m[(1, 2)],
        m[(0, 0)] / 2.0,
        m[(0, 1)] / 2.0,
        m[(0, 2)] / 2.0,
    );
    let mut best: Option<Vector3<f64>> = None;
    let (roots, count) = real_eigenvalues(&m);
    for &l in &roots[..count] {
        if let Some(v) = eigenvector(&m, l) {
            if 4.0 * v.x * v.z - v.y * v.y > 0.0 {
                best = Some(v);
                break;
            }
        }
    }
    let a1 = best?;
    let a2 = t * a1;
    // Undo the normalisation: x = (X − mx)/s.
    let (a, b, c, d, e, f) = (a1.x, a1.y, a1.z, a2.x, a2.y, a2.z);
    let (mx, my, s) = (mean.x, mean.y, inv);
    let big_a = a * s * s;
    let big_b = b * s * s;
    let big_c = c * s * s;
    let big_d = -2.0 * a * s * s * mx - b * s * s * my + d * s;
    let big_e = -b * s * s * mx - 2.0 * c * s * s * my + e * s;
    let big_f =
        a * s * s * mx * mx + b * s * s * mx * my + c * s * s * my * my - d * s * mx - e * s * my
            + f;
    let k = [big_a, big_b, big_c, big_d, big_e, big_f];
    k.iter()
        .all(|v| v.is_finite())
        .then(|| Conic::from_coefficients(k))
}

/// The homography of marker-plane points (metres) to ideal (undistorted) pixels.
pub fn ideal_homography(camera: &Camera, pose: &MarkerToCamera) -> Matrix3<f64> {
    let k = Matrix3::new(
        camera.fx(),
        0.0,
        camera.cx(),
        0.0,
        camera.fy(),
        camera.cy(),
        0.0,
        0.0,
        1.0,
    );
    let r = pose.rotation.matrix();
    let m = Matrix3::from_columns(&[
        r.column(0).into_owned(),
        r.column(1).into_owned(),
        pose.translation,
    ]);
    k * m
}

/// Image of a marker-plane circle's centre minus the centre of its image ellipse, ideal pixels
/// (`h` from [`ideal_homography`]): what to add to a circle's measured centre (its ellipse's,
/// or its region's centroid, the same for a filled ellipse) for the image of its centre.
pub fn circle_centre_bias(
    h: &Matrix3<f64>,
    center_m: Vector2<f64>,
    radius_m: f64,
) -> Option<Vector2<f64>> {
    let (x, y) = (center_m.x, center_m.y);
    let circle = Matrix3::new(
        1.0,
        0.0,
        -x,
        0.0,
        1.0,
        -y,
        -x,
        -y,
        x * x + y * y - radius_m * radius_m,
    );
    let hinv = h.try_inverse()?;
    let image = Conic {
        q: hinv.transpose() * circle * hinv,
    };
    let e = image.ellipse()?;
    let p = h * Vector3::new(x, y, 1.0);
    if p.z.abs() < 1e-12 {
        return None;
    }
    Some(Vector2::new(p.x / p.z, p.y / p.z) - e.center)
}

/// A pixel as an ideal (undistorted) pixel of the same camera's pinhole; `None` where the
/// lens model does not invert.
pub fn ideal_from_pixel(camera: &Camera, p: Vector2<f64>) -> Option<Vector2<f64>> {
    camera.normalized_from_pixel(p).map(|n| {
        Vector2::new(
            camera.fx() * n.x + camera.cx(),
            camera.fy() * n.y + camera.cy(),
        )
    })
}

/// An ideal (undistorted) pixel back through the camera's lens.
pub fn pixel_from_ideal(camera: &Camera, q: Vector2<f64>) -> Vector2<f64> {
    camera.pixel_from_normalized(Vector2::new(
        (q.x - camera.cx()) / camera.fx(),
        (q.y - camera.cy()) / camera.fy(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_ellipse_s_bounding_box_turns_with_it() {
        let e = |angle: f64| Ellipse {
            center: Vector2::new(3.0, -1.0),
            a: 4.0,
            b: 1.0,
            angle,
        };
        let (w, h) = e(0.0).half_extents();
        assert!((w - 4.0).abs() < 1e-12 && (h - 1.0).abs() < 1e-12);
        let (w, h) = e(std::f64::consts::FRAC_PI_2).half_extents();
        assert!((w - 1.0).abs() < 1e-12 && (h - 4.0).abs() < 1e-12);
        // At 45°, both halves are √((a² + b²) / 2).
        let (w, h) = e(std::f64::consts::FRAC_PI_4).half_extents();
        assert!((w - 8.5f64.sqrt()).abs() < 1e-12 && (h - w).abs() < 1e-12);
    }

    /// The image conic of circle (centre c, radius r) of the plane z = 0 under homography h.
    fn imaged_circle(h: &Matrix3<f64>, c: Vector2<f64>, r: f64) -> Conic {
        let q = Matrix3::new(
            1.0,
            0.0,
            -c.x,
            0.0,
            1.0,
            -c.y,
            -c.x,
            -c.y,
            c.norm_squared() - r * r,
        );
        let hi = h.try_inverse().unwrap();
        Conic {
            q: hi.transpose() * q * hi,
        }
    }

    proptest::proptest! {
        #[test]
        fn concentric_centre_is_the_image_of_the_centre(
            tilt in 0.0f64..1.1, yaw in 0.0f64..6.3, dist in 1.0f64..12.0,
            cx in -0.3f64..0.3, cy in -0.3f64..0.3, ratio in 0.5f64..0.95,
        ) {
            // A camera (f = 600 px) looking at the plane from `dist`, tilted and turned.
            let (st, ct) = tilt.sin_cos();
            let (sy, cy_) = yaw.sin_cos();
            let r = Matrix3::new(cy_, -sy, 0.0, sy, cy_, 0.0, 0.0, 0.0, 1.0)
                * Matrix3::new(1.0, 0.0, 0.0, 0.0, ct, -st, 0.0, st, ct);
            let t = Vector3::new(0.1, -0.2, dist);
            let k = Matrix3::new(600.0, 0.0, 640.0, 0.0, 600.0, 360.0, 0.0, 0.0, 1.0);
            let h = k * Matrix3::from_columns(&[r.column(0).into(), r.column(1).into(), t]);
            let centre = Vector2::new(cx, cy);
            let (a, b) = (imaged_circle(&h, centre, 0.48), imaged_circle(&h, centre, 0.48 * ratio));
            let want = h * Vector3::new(cx, cy, 1.0);
            let want = Vector2::new(want.x / want.z, want.y / want.z);
            let got = concentric_centre(&a, &b).unwrap();
            proptest::prop_assert!((got - want).norm() < 1e-6, "{got} vs {want}");
        }
    }

    proptest::proptest! {
        #[test]
        fn closed_form_eigenvalues_match_the_general_solver(v in proptest::collection::vec(-10.0f64..10.0, 9)) {
            let m = Matrix3::from_row_slice(&v);
            let (roots, count) = real_eigenvalues(&m);
            let scale = 1.0 + m.norm();
            let general: Vec<f64> = m
                .complex_eigenvalues()
                .iter()
                .filter(|l| l.im.abs() <= 1e-9 * scale)
                .map(|l| l.re)
                .collect();
            // Every real eigenvalue found by the Schur solver is among the closed form's roots,
            // and every root is an eigenvalue (det(M − λI) ≈ 0).
            for g in &general {
                proptest::prop_assert!(
                    roots[..count].iter().any(|r| (r - g).abs() <= 1e-6 * scale),
                    "{g} not in {:?}", &roots[..count]
                );
            }
            for r in &roots[..count] {
                let det = (m - Matrix3::identity() * *r).determinant();
                proptest::prop_assert!(det.abs() <= 1e-7 * scale.powi(3), "det {det} at {r}");
            }
        }
    }

    #[test]
    fn fit_recovers_an_ellipse_from_a_partial_arc() {
        let truth = Ellipse {
            center: Vector2::new(320.5, 210.25),
            a: 80.0,
            b: 35.0,
            angle: 0.6,
        };
        let pts: Vec<_> = (0..60).map(|i| truth.point(i as f64 * 0.07)).collect();
        let e = fit_ellipse(&pts).unwrap().ellipse().unwrap();
        assert!((e.center - truth.center).norm() < 1e-6, "{e:?}");
        assert!((e.a - truth.a).abs() < 1e-6 && (e.b - truth.b).abs() < 1e-6);
        let da = (e.angle - truth.angle).rem_euclid(std::f64::consts::PI);
        assert!(
            da < 1e-6 || (std::f64::consts::PI - da) < 1e-6,
            "{}",
            e.angle
        );
        let conic = truth.conic();
        assert!(pts.iter().all(|p| conic.sampson_distance(p) < 1e-9));
        assert!(
            (conic.sampson_distance(&(truth.center + Vector2::new(0.0, 0.0))) - 0.0).abs() > 1.0
        );
    }

    #[test]
    fn unit_frame_round_trip() {
        let e = Ellipse {
            center: Vector2::new(3.0, -2.0),
            a: 5.0,
            b: 2.0,
            angle: -1.1,
        };
        let p = Vector2::new(4.5, 1.0);
        assert!((e.from_unit(&e.to_unit(&p)) - p).norm() < 1e-12);
        assert!((e.to_unit(&e.point(0.4)).norm() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn degenerate_points_give_none() {
        let line: Vec<_> = (0..10)
            .map(|i| Vector2::new(i as f64, 2.0 * i as f64))
            .collect();
        assert!(fit_ellipse(&line).and_then(|c| c.ellipse()).is_none());
        assert!(fit_ellipse(&[Vector2::zeros(); 8]).is_none());
    }
}
