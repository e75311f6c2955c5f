//! Paper 001's image-plane Kalman filter of the marker centre (section 3.2.3, eq. 2–11): state
//! [x, y, dx, dy] in pixels and pixels per frame, constant velocity
//! A = [[1,0,1,0],[0,1,0,1],[0,0,1,0],[0,0,0,1]], control B = [1,1,0,0]ᵀ·u (the expected image
//! motion from the vehicle's own yaw command, 0 when unknown), H = [I₂ 0], and the paper's fixed
//! Q = 0.1·I₄ and R = e⁻³·I₂. Initialised on the first measurement; a frame without one is a
//! prediction only.

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Vector2, Vector4};

/// The filter.
#[derive(Clone, Debug, Default)]
pub struct CenterFilter {
    state: Option<(Vector4<f64>, Matrix4<f64>)>,
}

fn a() -> Matrix4<f64> {
    Matrix4::new(
        1.0, 0.0, 1.0, 0.0, //
        0.0, 1.0, 0.0, 1.0, //
        0.0, 0.0, 1.0, 0.0, //
        0.0, 0.0, 0.0, 1.0,
    )
}

fn h() -> Matrix2x4<f64> {
    Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
}

/// Process noise Q = 0.1·I (eq. 6).
pub const Q: f64 = 0.1;

/// Measurement noise R = e⁻³·I (eq. 8).
pub fn r() -> f64 {
    (-3.0f64).exp()
}

impl CenterFilter {
    /// A filter with no state yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// One frame: predicts with control `u` (eq. 2, 5), then corrects with the measured centre
    /// `z` when there is one (eq. 7, 9, 11). Returns the filtered centre, `None` before the first
    /// measurement. Non-finite measurements are ignored.
    pub fn step(&mut self, z: Option<Vector2<f64>>, u: f64) -> Option<Vector2<f64>> {
        let z = z.filter(|z| z.x.is_finite() && z.y.is_finite());
        let (mut x, mut p) = match (self.state, z) {
            (None, None) => return None,
            (None, Some(z)) => {
                let x = Vector4::new(z.x, z.y, 0.0, 0.0);
                self.state = Some((x, Matrix4::identity()));
                return Some(z);
            }
            (Some(s), _) => s,
        };
        let u = if u.is_finite() { u } else { 0.0 };
        x = a() * x + Vector4::new(1.0, 1.0, 0.0, 0.0) * u;
        p = a() * p * a().transpose() + Matrix4::identity() * Q;
        if let Some(z) = z {
            let s = h() * p * h().transpose() + Matrix2::identity() * r();
            if let Some(s_inv) = s.try_inverse() {
                let k = p * h().transpose() * s_inv;
                x += k * (z - h() * x);
                p = (Matrix4::identity() - k * h()) * p;
            }
        }
        self.state = Some((x, p));
        Some(Vector2::new(x[0], x[1]))
    }

    /// The estimated image velocity, pixels per frame.
    pub fn velocity(&self) -> Option<Vector2<f64>> {
        self.state.map(|(x, _)| Vector2::new(x[2], x[3]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::SplitMix64;

    #[test]
    fn follows_a_moving_centre_and_predicts_through_a_gap() {
        let mut f = CenterFilter::new();
        let truth = |k: usize| Vector2::new(100.0 + 2.0 * k as f64, 50.0 - 1.0 * k as f64);
        for k in 0..30 {
            f.step(Some(truth(k)), 0.0);
        }
        let v = f.velocity().expect("state");
        assert!((v - Vector2::new(2.0, -1.0)).norm() < 1e-3, "{v}");
        // Three frames without a measurement: constant-velocity prediction.
        let mut last = None;
        for _ in 0..3 {
            last = f.step(None, 0.0);
        }
        assert!((last.expect("prediction") - truth(32)).norm() < 1e-2);
    }

    #[test]
    fn with_the_papers_noise_settings_it_trusts_the_measurement() {
        // R = e⁻³ ≪ Q = 0.1: the gain is close to 1 and the estimate stays within a fraction
        // of the measurement noise of the raw centres, with no lag on a steady motion.
        let mut f = CenterFilter::new();
        let mut rng = SplitMix64::new(4);
        let mut worst_lag = 0.0f64;
        for k in 0..200 {
            let truth = Vector2::new(3.0 * k as f64, 0.0);
            let z = truth + Vector2::new(rng.gaussian(), rng.gaussian()) * 0.2;
            let est = f.step(Some(z), 0.0).expect("estimate");
            if k > 20 {
                worst_lag = worst_lag.max((est - truth).norm());
            }
        }
        assert!(worst_lag < 1.0, "{worst_lag}");
        assert!(f.step(Some(Vector2::new(f64::NAN, 0.0)), 0.0).is_some());
    }
}
