//! The camera model: pinhole intrinsics with `plumb_bob` (Brown–Conrady, OpenCV's default) or
//! `equidistant` (Kannala–Brandt fisheye, OpenCV's `fisheye` module) lens distortion.
//!
//! Conventions: camera frame x right, y down, z forward; a point (X, Y, Z) with Z > 0 has the
//! normalised coordinates (x, y) = (X/Z, Y/Z); the lens maps them to distorted normalised
//! coordinates (x_d, y_d), and the intrinsics to pixels u = fx·x_d + cx, v = fy·y_d + cy, with pixel
//! centres at integer coordinates (see [`crate::image`]).
//!
//! `plumb_bob`: r² = x² + y², x_d = x(1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2x²),
//! y_d = y(1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2y²) + 2 p2 x y.
//!
//! `equidistant`: θ = atan(r), θ_d = θ(1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸), (x_d, y_d) = (θ_d / r)(x, y).
//!
//! Unprojection inverts the lens by Newton's method with the analytic Jacobian, and checks the
//! result: a pixel whose inverse does not reproduce it to [`UNDISTORT_TOL_PX`] gives `None`.

use nalgebra::{Matrix2, Matrix2x3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Largest pixel error accepted when inverting the lens model.
pub const UNDISTORT_TOL_PX: f64 = 1e-7;

/// Lens distortion models.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum Distortion {
    /// An ideal pinhole.
    None,
    /// Radial k1 k2 k3 and tangential p1 p2 (ROS `plumb_bob`, OpenCV's 5-coefficient model).
    PlumbBob {
        /// r² radial coefficient.
        k1: f64,
        /// r⁴ radial coefficient.
        k2: f64,
        /// First tangential coefficient.
        p1: f64,
        /// Second tangential coefficient.
        p2: f64,
        /// r⁶ radial coefficient.
        k3: f64,
    },
    /// Fisheye θ_d = θ(1 + k1θ² + k2θ⁴ + k3θ⁶ + k4θ⁸) (ROS `equidistant`, OpenCV `fisheye`).
    Equidistant {
        /// θ² coefficient.
        k1: f64,
        /// θ⁴ coefficient.
        k2: f64,
        /// θ⁶ coefficient.
        k3: f64,
        /// θ⁸ coefficient.
        k4: f64,
    },
}

impl Distortion {
    /// The ROS `distortion_model` name.
    pub fn model_name(&self) -> &'static str {
        match self {
            Distortion::None | Distortion::PlumbBob { .. } => "plumb_bob",
            Distortion::Equidistant { .. } => "equidistant",
        }
    }

    /// The coefficients in ROS order (`D`): k1 k2 p1 p2 k3, or k1 k2 k3 k4.
    pub fn coefficients(&self) -> Vec<f64> {
        match *self {
            Distortion::None => vec![0.0; 5],
            Distortion::PlumbBob { k1, k2, p1, p2, k3 } => vec![k1, k2, p1, p2, k3],
            Distortion::Equidistant { k1, k2, k3, k4 } => vec![k1, k2, k3, k4],
        }
    }

    fn is_finite(&self) -> bool {
        match *self {
            Distortion::None => true,
            Distortion::PlumbBob { k1, k2, p1, p2, k3 } => {
                [k1, k2, p1, p2, k3].iter().all(|c| c.is_finite())
            }
            Distortion::Equidistant { k1, k2, k3, k4 } => {
                [k1, k2, k3, k4].iter().all(|c| c.is_finite())
            }
        }
    }

    /// Distorts normalised coordinates and returns the 2×2 Jacobian ∂(x_d, y_d)/∂(x, y).
    #[inline(always)]
    pub fn distort_with_jacobian(&self, p: Vector2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
        let (x, y) = (p.x, p.y);
        match *self {
            Distortion::None => (p, Matrix2::identity()),
            Distortion::PlumbBob { k1, k2, p1, p2, k3 } => {
                let r2 = x * x + y * y;
                let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
                let dradial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2); // ∂radial/∂(r²)
                let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
                let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
                let cross = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
                let j = Matrix2::new(
                    radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x,
                    cross,
                    cross,
                    radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x,
                );
                (Vector2::new(xd, yd), j)
            }
            Distortion::Equidistant { k1, k2, k3, k4 } => {
                let r = (x * x + y * y).sqrt();
                if r < 1e-10 {
                    return (p, Matrix2::identity());
                }
                let theta = r.atan();
                let t2 = theta * theta;
                let poly = 1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)));
                let theta_d = theta * poly;
                let dtheta_d =
                    1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)));
                let s = theta_d / r;
                let ds_dr = (dtheta_d / (1.0 + r * r) * r - theta_d) / (r * r);
                let g = ds_dr / r;
                let j = Matrix2::new(s + g * x * x, g * x * y, g * x * y, s + g * y * y);
                (Vector2::new(s * x, s * y), j)
            }
        }
    }

    /// Distorts normalised coordinates.
    pub fn distort(&self, p: Vector2<f64>) -> Vector2<f64> {
        self.distort_with_jacobian(p).0
    }

    /// Inverts [`Self::distort`] by Newton's method; `None` when it does not converge (a point
    /// outside the lens model's valid region).
    pub fn undistort(&self, pd: Vector2<f64>) -> Option<Vector2<f64>> {
        if !pd.x.is_finite() || !pd.y.is_finite() {
            return None;
        }
        match *self {
            Distortion::None => Some(pd),
            Distortion::Equidistant { k1, k2, k3, k4 } => {
                let rd = pd.norm();
                if rd < 1e-12 {
                    return Some(pd);
                }
                // Solve θ(1 + k1θ² + …) = r_d for θ in [0, π/2).
                let mut theta = rd.min(1.5);
                for _ in 0..50 {
                    let t2 = theta * theta;
                    let f = theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))) - rd;
                    let df =
                        1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)));
                    if df.abs() < 1e-12 {
                        return None;
                    }
                    let step = f / df;
                    theta -= step;
                    if step.abs() < 1e-15 {
                        break;
                    }
                }
                if !(0.0..std::f64::consts::FRAC_PI_2 - 1e-6).contains(&theta) {
                    return None;
                }
                let p = pd * (theta.tan() / rd);
                let back = self.distort(p);
                ((back - pd).norm() < 1e-12_f64.max(rd * 1e-11)).then_some(p)
            }
            Distortion::PlumbBob { k1, k2, k3, .. } => {
                // Start from the radial part undone at the distorted radius (off by O(k1² r⁵)
                // instead of O(k1 r³): one Newton step fewer on most lenses), when that is a
                // sane guess (a shrink factor near one).
                let r2 = pd.norm_squared();
                let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
                let mut p = if (0.5..2.0).contains(&radial) {
                    pd / radial
                } else {
                    pd
                };
                // Each step a dependent chain (the lens, then a 2×2 solve): squared norms, no
                // square roots; the last evaluation is the check when it converged.
                let mut last = None;
                for _ in 0..50 {
                    let (d, j) = self.distort_with_jacobian(p);
                    let residual = d - pd;
                    if residual.norm_squared() < 1e-30 {
                        last = Some((d, j));
                        break;
                    }
                    let det = j.determinant();
                    if det == 0.0 {
                        return None;
                    }
                    let step = Vector2::new(
                        j[(1, 1)] * residual.x - j[(0, 1)] * residual.y,
                        j[(0, 0)] * residual.y - j[(1, 0)] * residual.x,
                    ) / det;
                    p -= step;
                    if !p.x.is_finite() || !p.y.is_finite() {
                        return None;
                    }
                    if step.norm_squared() < 1e-32 {
                        break;
                    }
                }
                let (back, j) = last.unwrap_or_else(|| self.distort_with_jacobian(p));
                // Reject the far branch of the polynomial where the lens folds back.
                (j.determinant() > 0.0 && (back - pd).norm() < 1e-12).then_some(p)
            }
        }
    }
}

/// Errors in camera parameters.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CameraError {
    /// A parameter is NaN, infinite, zero or negative where it must be positive.
    #[error("camera parameter {name} is {value}, it must be {must}")]
    Invalid {
        /// The parameter's name (`fx`, `image_width`, `k1`…).
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        must: &'static str,
    },
}

/// The widest or tallest image a camera may have, pixels.
pub const MAX_SIDE_PX: usize = 1 << 16;
/// The most pixels a camera's image may have (2²⁸, 268 megapixels: several times the largest
/// sensors flown).
pub const MAX_PIXELS: usize = 1 << 28;

/// A calibrated camera: image size, pinhole intrinsics and lens distortion. Built with
/// [`Camera::new`], which checks every parameter, so a `Camera` is always usable.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    width: usize,
    height: usize,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    distortion: Distortion,
}

impl Camera {
    /// Checks and builds a camera. Focal lengths and image size must be positive and finite, the
    /// principal point and distortion coefficients finite.
    pub fn new(
        width: usize,
        height: usize,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        distortion: Distortion,
    ) -> Result<Self, CameraError> {
        let positive = [
            ("image_width", width as f64),
            ("image_height", height as f64),
            ("fx", fx),
            ("fy", fy),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(CameraError::Invalid {
                    name,
                    value,
                    must: "positive and finite",
                });
            }
        }
        // A side of more than 65536 pixels or a frame of more than 2²⁸ (268 megapixels) is no
        // camera's: refused here, before a detector or a decoder sizes a buffer from it.
        for (name, value) in [("image_width", width), ("image_height", height)] {
            if value > MAX_SIDE_PX {
                return Err(CameraError::Invalid {
                    name,
                    value: value as f64,
                    must: "at most 65536 pixels",
                });
            }
        }
        if width * height > MAX_PIXELS {
            return Err(CameraError::Invalid {
                name: "image_width × image_height",
                value: (width * height) as f64,
                must: "at most 2^28 (268 million) pixels",
            });
        }
        for (name, value) in [("cx", cx), ("cy", cy)] {
            if !value.is_finite() {
                return Err(CameraError::Invalid {
                    name,
                    value,
                    must: "finite",
                });
            }
        }
        if !distortion.is_finite() {
            return Err(CameraError::Invalid {
                name: "distortion_coefficients",
                value: f64::NAN,
                must: "finite",
            });
        }
        Ok(Self {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            distortion,
        })
    }

    /// A distortion-free camera with square pixels, the principal point at the image centre and
    /// the given horizontal field of view in degrees.
    pub fn from_hfov(width: usize, height: usize, hfov_deg: f64) -> Result<Self, CameraError> {
        Self::from_hfov_with_lens(width, height, hfov_deg, Distortion::None)
    }

    /// A camera with square pixels, the principal point at the image centre, lens `distortion`,
    /// and the focal length that makes the left and right image edges (half a width from the
    /// centre) see `hfov_deg`/2 off axis through that lens.
    pub fn from_hfov_with_lens(
        width: usize,
        height: usize,
        hfov_deg: f64,
        distortion: Distortion,
    ) -> Result<Self, CameraError> {
        if !(hfov_deg > 0.0 && hfov_deg < 180.0) {
            return Err(CameraError::Invalid {
                name: "hfov_deg",
                value: hfov_deg,
                must: "in (0, 180)",
            });
        }
        // Distorted normalised radius of a ray hfov/2 off axis.
        let edge = distortion
            .distort(Vector2::new((hfov_deg.to_radians() / 2.0).tan(), 0.0))
            .x;
        if !(edge > 0.0) {
            return Err(CameraError::Invalid {
                name: "hfov_deg",
                value: hfov_deg,
                must: "within the lens model's range",
            });
        }
        let f = width as f64 / 2.0 / edge;
        Self::new(
            width,
            height,
            f,
            f,
            (width as f64 - 1.0) / 2.0,
            (height as f64 - 1.0) / 2.0,
            distortion,
        )
    }

    /// The camera of a region of interest: the same lens, seeing only the `width` × `height`
    /// pixels from (col, row), so that a point projects to its full-frame pixel minus (col, row).
    pub fn cropped(
        &self,
        col: usize,
        row: usize,
        width: usize,
        height: usize,
    ) -> Result<Self, CameraError> {
        Self::new(
            width,
            height,
            self.fx,
            self.fy,
            self.cx - col as f64,
            self.cy - row as f64,
            self.distortion,
        )
    }

    /// The same camera with another lens distortion.
    pub fn with_distortion(&self, distortion: Distortion) -> Result<Self, CameraError> {
        Self::new(
            self.width,
            self.height,
            self.fx,
            self.fy,
            self.cx,
            self.cy,
            distortion,
        )
    }

    /// Image width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Image height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }
    /// Horizontal focal length in pixels.
    pub fn fx(&self) -> f64 {
        self.fx
    }
    /// Vertical focal length in pixels.
    pub fn fy(&self) -> f64 {
        self.fy
    }
    /// Principal point, u.
    pub fn cx(&self) -> f64 {
        self.cx
    }
    /// Principal point, v.
    pub fn cy(&self) -> f64 {
        self.cy
    }
    /// The lens distortion.
    pub fn distortion(&self) -> &Distortion {
        &self.distortion
    }

    /// True when (u, v) lies on the image (within the outer pixel edges).
    pub fn contains(&self, uv: Vector2<f64>) -> bool {
        uv.x >= -0.5
            && uv.y >= -0.5
            && uv.x < self.width as f64 - 0.5
            && uv.y < self.height as f64 - 0.5
    }

    /// Pixel of distorted normalised coordinates.
    pub fn pixel_from_distorted(&self, pd: Vector2<f64>) -> Vector2<f64> {
        Vector2::new(self.fx * pd.x + self.cx, self.fy * pd.y + self.cy)
    }

    /// Distorted normalised coordinates of a pixel.
    pub fn distorted_from_pixel(&self, uv: Vector2<f64>) -> Vector2<f64> {
        Vector2::new((uv.x - self.cx) / self.fx, (uv.y - self.cy) / self.fy)
    }

    /// Pixel of undistorted normalised coordinates (through the lens).
    pub fn pixel_from_normalized(&self, p: Vector2<f64>) -> Vector2<f64> {
        self.pixel_from_distorted(self.distortion.distort(p))
    }

    /// Undistorted normalised coordinates of a pixel, `None` where the lens model cannot be
    /// inverted.
    pub fn normalized_from_pixel(&self, uv: Vector2<f64>) -> Option<Vector2<f64>> {
        self.distortion.undistort(self.distorted_from_pixel(uv))
    }

    /// Projects a point in camera coordinates to pixels; `None` behind the camera.
    pub fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        if !(p.z > 1e-9) {
            return None;
        }
        Some(self.pixel_from_normalized(Vector2::new(p.x / p.z, p.y / p.z)))
    }

    /// Projects a point and returns the 2×3 Jacobian ∂(u, v)/∂(X, Y, Z); `None` behind the camera.
    #[inline(always)]
    pub fn project_with_jacobian(
        &self,
        p: &Vector3<f64>,
    ) -> Option<(Vector2<f64>, Matrix2x3<f64>)> {
        if !(p.z > 1e-9) {
            return None;
        }
        let iz = 1.0 / p.z;
        let n = Vector2::new(p.x * iz, p.y * iz);
        let (d, jd) = self.distortion.distort_with_jacobian(n);
        // K·J_d·∂n/∂P with ∂n/∂P = [[1/Z, 0, −X/Z²], [0, 1/Z, −Y/Z²]], multiplied out (every
        // pose refinement runs this per point and iteration): row i of K·J_d is (a, b), and
        // its product with ∂n/∂P is (a, b, −(a·x + b·y)) / Z for n = (x, y).
        let row = |a: f64, b: f64| [a * iz, b * iz, -(a * n.x + b * n.y) * iz];
        let (r0, r1) = (
            row(self.fx * jd[(0, 0)], self.fx * jd[(0, 1)]),
            row(self.fy * jd[(1, 0)], self.fy * jd[(1, 1)]),
        );
        Some((
            self.pixel_from_distorted(d),
            Matrix2x3::new(r0[0], r0[1], r0[2], r1[0], r1[1], r1[2]),
        ))
    }

    /// The viewing ray of a pixel as (x, y, 1) in camera coordinates; `None` where the lens model
    /// cannot be inverted.
    pub fn unproject(&self, uv: Vector2<f64>) -> Option<Vector3<f64>> {
        self.normalized_from_pixel(uv)
            .map(|n| Vector3::new(n.x, n.y, 1.0))
    }

    /// Horizontal field of view in degrees, measured through the lens at the image edges.
    pub fn hfov_deg(&self) -> f64 {
        let edge = |u: f64| {
            self.unproject(Vector2::new(u, self.cy))
                .map(|r| r.x.atan().abs())
                .unwrap_or(std::f64::consts::FRAC_PI_2)
        };
        (edge(-0.5) + edge(self.width as f64 - 0.5)).to_degrees()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;

    pub(crate) fn plumb_bob_camera() -> Camera {
        Camera::new(
            640,
            480,
            520.0,
            518.0,
            322.5,
            241.0,
            Distortion::PlumbBob {
                k1: -0.28,
                k2: 0.09,
                p1: 0.001,
                p2: -0.0005,
                k3: -0.01,
            },
        )
        .unwrap()
    }

    /// A 1280×1024 fisheye with a 140° horizontal field of view.
    pub(crate) fn fisheye_camera() -> Camera {
        let d = Distortion::Equidistant {
            k1: -0.02,
            k2: 0.003,
            k3: -0.0004,
            k4: 0.00002,
        };
        Camera::from_hfov_with_lens(1280, 1024, 140.0, d).unwrap()
    }

    #[test]
    fn fisheye_has_140_degree_field_of_view() {
        assert!((fisheye_camera().hfov_deg() - 140.0).abs() < 0.1);
    }

    #[test]
    fn rejects_non_positive_or_nan_parameters() {
        let e = Camera::new(640, 480, 0.0, 1.0, 1.0, 1.0, Distortion::None).unwrap_err();
        assert!(matches!(e, CameraError::Invalid { name: "fx", .. }));
        assert!(Camera::new(640, 480, 1.0, f64::NAN, 1.0, 1.0, Distortion::None).is_err());
        assert!(Camera::new(0, 480, 1.0, 1.0, 1.0, 1.0, Distortion::None).is_err());
        let nan = Distortion::PlumbBob {
            k1: f64::NAN,
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
            k3: 0.0,
        };
        assert!(Camera::new(640, 480, 1.0, 1.0, 1.0, 1.0, nan).is_err());
        // Sizes no camera has: refused before anything is sized from them.
        let huge = |w, h| Camera::new(w, h, 1.0, 1.0, 1.0, 1.0, Distortion::None);
        assert!(huge(100_000, 10).is_err() && huge(10, 100_000).is_err());
        assert!(huge(40_000, 25_000).is_err(), "10⁹ pixels");
        assert!(huge(usize::MAX, usize::MAX).is_err());
        assert!(huge(16_384, 16_384).is_ok() && huge(3840, 2160).is_ok());
    }

    fn check_jacobian(cam: &Camera, p: Vector3<f64>) {
        let (_, j) = cam.project_with_jacobian(&p).unwrap();
        for k in 0..3 {
            let mut dp = Vector3::zeros();
            dp[k] = 1e-6;
            let num = (cam.project(&(p + dp)).unwrap() - cam.project(&(p - dp)).unwrap()) / 2e-6;
            let col = j.column(k);
            assert!(
                (num - col).norm() < 1e-3 * (1.0 + col.norm()),
                "{num} vs {col}"
            );
        }
    }

    #[test]
    fn projection_jacobian_matches_finite_differences() {
        check_jacobian(&plumb_bob_camera(), Vector3::new(0.3, -0.2, 1.1));
        check_jacobian(&fisheye_camera(), Vector3::new(1.3, -0.9, 0.7));
        check_jacobian(
            &Camera::from_hfov(640, 480, 90.0).unwrap(),
            Vector3::new(0.1, 0.2, 2.0),
        );
    }

    #[test]
    fn cropped_camera_shifts_pixels() {
        let cam = plumb_bob_camera();
        let roi = cam.cropped(100, 50, 200, 150).unwrap();
        let p = Vector3::new(0.1, -0.05, 1.3);
        let d = cam.project(&p).unwrap() - roi.project(&p).unwrap();
        assert!((d - Vector2::new(100.0, 50.0)).norm() < 1e-9);
        assert_eq!((roi.width(), roi.height()), (200, 150));
    }

    #[test]
    fn point_behind_the_camera_does_not_project() {
        assert!(plumb_bob_camera()
            .project(&Vector3::new(0.0, 0.0, -1.0))
            .is_none());
    }

    proptest! {
        #[test]
        fn plumb_bob_round_trip_across_the_image(fu in 0.0f64..1.0, fv in 0.0f64..1.0) {
            let cam = plumb_bob_camera();
            let uv = Vector2::new(fu * 640.0 - 0.5, fv * 480.0 - 0.5);
            let ray = cam.unproject(uv).expect("every pixel of the image unprojects");
            let back = cam.project(&ray).unwrap();
            prop_assert!((back - uv).norm() < 1e-6, "{uv} -> {back}");
        }

        #[test]
        fn fisheye_round_trip_across_the_image(fu in 0.0f64..1.0, fv in 0.0f64..1.0) {
            // The 140° lens's image corners look more than 90° off axis, where no forward ray
            // exists: those pixels give None. Every pixel inside that radius round-trips.
            let cam = fisheye_camera();
            let uv = Vector2::new(fu * 1280.0 - 0.5, fv * 1024.0 - 0.5);
            let theta_d_90 = {
                let Distortion::Equidistant { k1, k2, k3, k4 } = *cam.distortion() else {
                    unreachable!("fisheye_camera is equidistant")
                };
                let t = std::f64::consts::FRAC_PI_2;
                let t2 = t * t;
                t * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
            };
            let d = cam.distorted_from_pixel(uv);
            match cam.unproject(uv) {
                Some(ray) => {
                    let back = cam.project(&ray).unwrap();
                    prop_assert!((back - uv).norm() < 1e-6, "{uv} -> {back}");
                }
                None => prop_assert!(
                    d.norm() > 0.999 * theta_d_90,
                    "{uv} (θ_d = {}) does not unproject",
                    d.norm()
                ),
            }
        }

        #[test]
        fn fisheye_pixels_within_90_degrees_all_unproject(a in 0.0f64..std::f64::consts::TAU, f in 0.0f64..0.999) {
            let cam = fisheye_camera();
            let Distortion::Equidistant { k1, k2, k3, k4 } = *cam.distortion() else {
                unreachable!("fisheye_camera is equidistant")
            };
            let t = std::f64::consts::FRAC_PI_2;
            let t2 = t * t;
            let theta_d_90 = t * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))));
            let d = Vector2::new(a.cos(), a.sin()) * (f * theta_d_90);
            let uv = cam.pixel_from_distorted(d);
            prop_assume!(uv.x >= -0.5 && uv.y >= -0.5 && uv.x <= 1279.5 && uv.y <= 1023.5);
            prop_assert!(cam.unproject(uv).is_some(), "{uv}");
        }

        #[test]
        fn project_then_unproject_returns_the_ray(x in -0.6f64..0.6, y in -0.45f64..0.45) {
            let cam = plumb_bob_camera();
            let p = Vector3::new(x, y, 1.0);
            let uv = cam.project(&p).unwrap();
            let ray = cam.unproject(uv).unwrap();
            prop_assert!((ray - p).norm() < 1e-9);
        }
    }
}
