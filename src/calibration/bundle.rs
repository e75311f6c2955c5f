//! Levenberg–Marquardt over intrinsics, lens distortion and every view's pose: minimises the
//! sum of squared pixel reprojection errors of all board corners in all views (what OpenCV's
//! `calibrateCamera` minimises).
//!
//! Parameters: fx, fy, cx, cy, the lens coefficients (k1 k2 p1 p2 k3 for `plumb_bob`, k1..k4 for
//! `equidistant`), and per view a rotation update ω (R ← exp([ω]×)·R, as in [`crate::pose::lm`])
//! and a translation. The Jacobians are analytic. The normal equations are assembled block by
//! block (intrinsics × intrinsics, intrinsics × view, view × view) and solved densely: with a
//! few dozen views that is a matrix of a few hundred rows, far from needing a sparse solver.
//! The loop (damping, acceptance, stopping) is the pose's: [`crate::pose::lm::levenberg_marquardt`].

use nalgebra::{DMatrix, DVector, Matrix2x3, Matrix3, Rotation3, SMatrix, Vector2, Vector3};

use crate::pose::lm::{levenberg_marquardt, LmLoop};

use crate::geometry::{skew, Distortion};

/// Lens distortion model to estimate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum LensModel {
    /// Brown–Conrady k1 k2 p1 p2 k3 (ROS `plumb_bob`, OpenCV's default).
    #[cfg_attr(feature = "cli", value(name = "plumb_bob"))]
    PlumbBob,
    /// Kannala–Brandt k1..k4 (ROS `equidistant`, OpenCV's `fisheye`).
    #[cfg_attr(feature = "cli", value(name = "equidistant"))]
    Equidistant,
}

/// Intrinsic slots: fx, fy, cx, cy, then five lens coefficients (the fifth unused by
/// `equidistant`).
pub const INTRINSIC_SLOTS: usize = 9;

/// Camera intrinsics and lens coefficients in one vector of [`INTRINSIC_SLOTS`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// The lens model.
    pub model: LensModel,
    /// fx, fy, cx, cy, then k1 k2 p1 p2 k3 (`plumb_bob`) or k1 k2 k3 k4 0 (`equidistant`).
    pub values: [f64; INTRINSIC_SLOTS],
}

impl Intrinsics {
    /// The lens as the camera model's [`Distortion`].
    pub fn distortion(&self) -> Distortion {
        let d = &self.values[4..];
        match self.model {
            LensModel::PlumbBob => Distortion::PlumbBob {
                k1: d[0],
                k2: d[1],
                p1: d[2],
                p2: d[3],
                k3: d[4],
            },
            LensModel::Equidistant => Distortion::Equidistant {
                k1: d[0],
                k2: d[1],
                k3: d[2],
                k4: d[3],
            },
        }
    }

    /// Projects camera-frame point `p`; returns the pixel, ∂pixel/∂slots and ∂pixel/∂p, or
    /// `None` behind the camera.
    pub fn project(
        &self,
        p: &Vector3<f64>,
    ) -> Option<(
        Vector2<f64>,
        SMatrix<f64, 2, INTRINSIC_SLOTS>,
        Matrix2x3<f64>,
    )> {
        if !(p.z > 1e-9) {
            return None;
        }
        let v = &self.values;
        let (fx, fy, cx, cy) = (v[0], v[1], v[2], v[3]);
        let iz = 1.0 / p.z;
        let n = Vector2::new(p.x * iz, p.y * iz);
        let dn_dp = Matrix2x3::new(iz, 0.0, -n.x * iz, 0.0, iz, -n.y * iz);
        let (nd, jd) = self.distortion().distort_with_jacobian(n);
        let dnd_dk = self.lens_coefficient_jacobian(n);
        let uv = Vector2::new(fx * nd.x + cx, fy * nd.y + cy);
        let mut ji = SMatrix::<f64, 2, INTRINSIC_SLOTS>::zeros();
        ji[(0, 0)] = nd.x;
        ji[(1, 1)] = nd.y;
        ji[(0, 2)] = 1.0;
        ji[(1, 3)] = 1.0;
        for k in 0..5 {
            ji[(0, 4 + k)] = fx * dnd_dk[(0, k)];
            ji[(1, 4 + k)] = fy * dnd_dk[(1, k)];
        }
        let mut jp = jd * dn_dp;
        jp.row_mut(0).scale_mut(fx);
        jp.row_mut(1).scale_mut(fy);
        Some((uv, ji, jp))
    }

    /// ∂(x_d, y_d)/∂(lens coefficients) at normalised point `n`.
    fn lens_coefficient_jacobian(&self, n: Vector2<f64>) -> SMatrix<f64, 2, 5> {
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let mut j = SMatrix::<f64, 2, 5>::zeros();
        match self.model {
            LensModel::PlumbBob => {
                let (r4, r6) = (r2 * r2, r2 * r2 * r2);
                j[(0, 0)] = x * r2;
                j[(0, 1)] = x * r4;
                j[(0, 2)] = 2.0 * x * y;
                j[(0, 3)] = r2 + 2.0 * x * x;
                j[(0, 4)] = x * r6;
                j[(1, 0)] = y * r2;
                j[(1, 1)] = y * r4;
                j[(1, 2)] = r2 + 2.0 * y * y;
                j[(1, 3)] = 2.0 * x * y;
                j[(1, 4)] = y * r6;
            }
            LensModel::Equidistant => {
                let r = r2.sqrt();
                if r > 1e-12 {
                    let theta = r.atan();
                    let t2 = theta * theta;
                    let mut power = theta * t2; // θ³, θ⁵, θ⁷, θ⁹
                    for k in 0..4 {
                        j[(0, k)] = x / r * power;
                        j[(1, k)] = y / r * power;
                        power *= t2;
                    }
                }
            }
        }
        j
    }
}

/// What [`adjust`] may change.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BundleOptions {
    /// Keep cx, cy at their initial values.
    pub fix_principal_point: bool,
    /// Keep p1 = p2 = 0 (`plumb_bob` only).
    pub zero_tangential: bool,
    /// Keep k3 = 0 (`plumb_bob` only; OpenCV's CALIB_FIX_K3).
    pub fix_k3: bool,
    /// Most iterations.
    pub max_iterations: usize,
}

impl Default for BundleOptions {
    fn default() -> Self {
        Self {
            fix_principal_point: false,
            zero_tangential: false,
            fix_k3: false,
            max_iterations: 200,
        }
    }
}

impl BundleOptions {
    /// The intrinsic slots that are estimated.
    pub fn free_slots(&self, model: LensModel) -> Vec<usize> {
        let mut free = vec![0, 1];
        if !self.fix_principal_point {
            free.extend([2, 3]);
        }
        match model {
            LensModel::PlumbBob => {
                free.extend([4, 5]);
                if !self.zero_tangential {
                    free.extend([6, 7]);
                }
                if !self.fix_k3 {
                    free.push(8);
                }
            }
            LensModel::Equidistant => free.extend([4, 5, 6, 7]),
        }
        free
    }
}

/// One view: the detected corners, in the order of the board points.
#[derive(Clone, Debug)]
pub struct ViewPose {
    /// Board-to-camera rotation.
    pub rotation: Rotation3<f64>,
    /// Board-to-camera translation (metres).
    pub translation: Vector3<f64>,
}

/// The optimum.
#[derive(Clone, Debug)]
pub struct BundleResult {
    /// Estimated intrinsics.
    pub intrinsics: Intrinsics,
    /// Estimated pose of every view.
    pub poses: Vec<ViewPose>,
    /// Root mean square reprojection error over all corners (pixels).
    pub rms_px: f64,
    /// Standard deviation of each intrinsic slot (σ²(JᵀJ)⁻¹ with σ² the residual variance);
    /// zero for fixed slots.
    pub std_dev: [f64; INTRINSIC_SLOTS],
    /// Iterations run.
    pub iterations: usize,
}

struct Linearized {
    sse: f64,
    normal: DMatrix<f64>,
    gradient: DVector<f64>,
}

fn linearize(
    intr: &Intrinsics,
    poses: &[ViewPose],
    board: &[Vector3<f64>],
    observations: &[Vec<Vector2<f64>>],
    free: &[usize],
) -> Option<Linearized> {
    let nf = free.len();
    let m = nf + 6 * poses.len();
    let mut normal = DMatrix::zeros(m, m);
    let mut gradient = DVector::zeros(m);
    let mut sse = 0.0;
    for (v, (pose, obs)) in poses.iter().zip(observations).enumerate() {
        let off = nf + 6 * v;
        let mut a_vv = SMatrix::<f64, 6, 6>::zeros();
        let mut g_v = SMatrix::<f64, 6, 1>::zeros();
        let mut a_iv = DMatrix::<f64>::zeros(nf, 6);
        for (x, uv) in board.iter().zip(obs) {
            let rx = pose.rotation * x;
            let p = rx + pose.translation;
            let (proj, ji_all, jp) = intr.project(&p)?;
            let r = proj - uv;
            sse += r.norm_squared();
            let mut dp = SMatrix::<f64, 3, 6>::zeros();
            dp.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&Matrix3::identity());
            dp.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(&rx)));
            let jv = jp * dp;
            a_vv += jv.transpose() * jv;
            g_v += jv.transpose() * r;
            for (a, &sa) in free.iter().enumerate() {
                let ja = ji_all.column(sa);
                gradient[a] += ja.dot(&r);
                for (b, &sb) in free.iter().enumerate().skip(a) {
                    normal[(a, b)] += ja.dot(&ji_all.column(sb));
                }
                let row = ja.transpose() * jv;
                for c in 0..6 {
                    a_iv[(a, c)] += row[c];
                }
            }
        }
        normal.view_mut((off, off), (6, 6)).copy_from(&a_vv);
        gradient.rows_mut(off, 6).copy_from(&g_v);
        normal.view_mut((0, off), (nf, 6)).copy_from(&a_iv);
        normal
            .view_mut((off, 0), (6, nf))
            .copy_from(&a_iv.transpose());
    }
    for a in 0..nf {
        for b in a + 1..nf {
            normal[(b, a)] = normal[(a, b)];
        }
    }
    Some(Linearized {
        sse,
        normal,
        gradient,
    })
}

fn apply(
    intr: &Intrinsics,
    poses: &[ViewPose],
    free: &[usize],
    delta: &DVector<f64>,
) -> (Intrinsics, Vec<ViewPose>) {
    let mut out = *intr;
    for (a, &s) in free.iter().enumerate() {
        out.values[s] += delta[a];
    }
    let nf = free.len();
    let poses = poses
        .iter()
        .enumerate()
        .map(|(v, p)| {
            let d = delta.rows(nf + 6 * v, 6);
            ViewPose {
                rotation: Rotation3::from_scaled_axis(Vector3::new(d[3], d[4], d[5])) * p.rotation,
                translation: p.translation + Vector3::new(d[0], d[1], d[2]),
            }
        })
        .collect();
    (out, poses)
}

/// Minimises the reprojection error from `initial` and `poses`. `board` holds the board's points
/// (z = 0), `observations[v][i]` the pixel of board point i in view v. `None` when the start
/// puts a corner behind the camera.
pub fn adjust(
    initial: Intrinsics,
    poses: Vec<ViewPose>,
    board: &[Vector3<f64>],
    observations: &[Vec<Vector2<f64>>],
    options: &BundleOptions,
) -> Option<BundleResult> {
    let free = options.free_slots(initial.model);
    // The pose's loop ([`levenberg_marquardt`]); the step removes the residual r = observed −
    // projected, −r being what `linearize` sums.
    let evaluate = |(intr, poses): &(Intrinsics, Vec<ViewPose>)| {
        linearize(intr, poses, board, observations, &free).map(|l| (l.sse, l.normal, -l.gradient))
    };
    let step = |(intr, poses): &(Intrinsics, Vec<ViewPose>), delta: &DVector<f64>| {
        apply(intr, poses, &free, delta)
    };
    let rules = LmLoop {
        max_iterations: options.max_iterations,
        min_step: 1e-12,
        relative_tolerance: 1e-12,
    };
    let out = levenberg_marquardt((initial, poses), evaluate, step, &rules)?;
    let ((intr, poses), iterations) = (out.state, out.iterations);
    let (sse, normal) = (out.sse, out.normal);
    let n_res = 2 * board.len() * observations.len();
    let m = normal.nrows();
    let sigma2 = if n_res > m {
        sse / (n_res - m) as f64
    } else {
        0.0
    };
    let mut std_dev = [0.0; INTRINSIC_SLOTS];
    if let Some(inv) = normal.try_inverse() {
        for (a, &s) in free.iter().enumerate() {
            std_dev[s] = (sigma2 * inv[(a, a)]).max(0.0).sqrt();
        }
    }
    let points = (board.len() * observations.len()).max(1) as f64;
    Some(BundleResult {
        intrinsics: intr,
        poses,
        rms_px: (sse / points).sqrt(),
        std_dev,
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analytic_jacobians_match_finite_differences() {
        for model in [LensModel::PlumbBob, LensModel::Equidistant] {
            let intr = Intrinsics {
                model,
                values: [520.0, 515.0, 320.0, 240.0, -0.2, 0.05, 0.001, -0.002, 0.01],
            };
            let p = Vector3::new(0.3, -0.2, 0.9);
            let (uv, ji, jp) = intr.project(&p).expect("in front");
            let h = 1e-6;
            for s in 0..INTRINSIC_SLOTS {
                let mut b = intr;
                b.values[s] += h;
                let (uv2, _, _) = b.project(&p).expect("in front");
                let num = (uv2 - uv) / h;
                let scale = ji.column(s).norm().max(1.0);
                assert!(
                    (num - ji.column(s)).norm() < 1e-4 * scale,
                    "{model:?} slot {s}"
                );
            }
            for k in 0..3 {
                let mut q = p;
                q[k] += h;
                let (uv2, _, _) = intr.project(&q).expect("in front");
                let num = (uv2 - uv) / h;
                assert!((num - jp.column(k)).norm() < 1e-3, "{model:?} dp{k}");
            }
        }
    }
}
