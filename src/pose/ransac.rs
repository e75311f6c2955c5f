//! RANSAC over the P3P solver, then LM refinement on the inliers.
//!
//! With n ≤ [`RansacParams::exhaustive_up_to`] correspondences every triple is tried (20 triples
//! for 6 points), which is both faster and deterministic; above that, triples are drawn from a
//! seeded stream and the number of draws adapts to the inlier ratio found so far
//! (Fischler & Bolles 1981): N = log(1 − confidence) / log(1 − w³).

use nalgebra::Vector3;

use super::p3p::solve_p3p;
use super::{refine_lm, Correspondence, LmParams, PoseError, PoseEstimate};
use crate::geometry::{Camera, MarkerToCamera};
use crate::random::SplitMix64;

/// Parameters of [`solve_ransac`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RansacParams {
    /// A correspondence is an inlier when it reprojects within this many pixels (default 3.0).
    pub threshold_px: f64,
    /// Most random triples drawn (default 300).
    pub max_iterations: usize,
    /// Wanted probability of drawing one all-inlier triple (default 0.999).
    pub confidence: f64,
    /// Fewest inliers for a pose to be returned (default 4: three always fit exactly).
    pub min_inliers: usize,
    /// Try every triple up to this many correspondences (default 8, 56 triples).
    pub exhaustive_up_to: usize,
    /// Seed of the sampling stream (default 0).
    pub seed: u64,
}

impl Default for RansacParams {
    fn default() -> Self {
        Self {
            threshold_px: 3.0,
            max_iterations: 300,
            confidence: 0.999,
            min_inliers: 4,
            exhaustive_up_to: 8,
            seed: 0,
        }
    }
}

/// The RANSAC result: the refined pose and which correspondences were inliers.
#[derive(Clone, Debug, PartialEq)]
pub struct RansacResult {
    /// Pose refined on the inliers.
    pub estimate: PoseEstimate,
    /// `inliers[i]` is true when correspondence i was used.
    pub inliers: Vec<bool>,
}

fn score(
    corrs: &[Correspondence],
    camera: &Camera,
    pose: &MarkerToCamera,
    threshold_px: f64,
) -> (usize, f64) {
    let t2 = threshold_px * threshold_px;
    let mut count = 0;
    let mut cost = 0.0;
    for c in corrs {
        let e2 = camera
            .project(&pose.apply(&c.marker_m))
            .map_or(f64::INFINITY, |uv| (uv - c.image_px).norm_squared());
        if e2 < t2 {
            count += 1;
            cost += e2;
        } else {
            cost += t2;
        }
    }
    (count, cost)
}

/// Robust pose from correspondences with outliers (any 3D layout, at least 4 points).
/// `Ok(None)` when no hypothesis reaches `min_inliers`.
pub fn solve_ransac(
    corrs: &[Correspondence],
    camera: &Camera,
    params: &RansacParams,
    lm_params: &LmParams,
) -> Result<Option<RansacResult>, PoseError> {
    let n = corrs.len();
    if n < 4 {
        return Err(PoseError::TooFewPoints { needed: 4, got: n });
    }
    let rays: Vec<Option<Vector3<f64>>> =
        corrs.iter().map(|c| camera.unproject(c.image_px)).collect();
    let mut best: Option<(usize, f64, MarkerToCamera)> = None;
    let try_triple =
        |i: usize, j: usize, k: usize, best: &mut Option<(usize, f64, MarkerToCamera)>| {
            let (Some(ri), Some(rj), Some(rk)) = (rays[i], rays[j], rays[k]) else {
                return;
            };
            let pts = [corrs[i].marker_m, corrs[j].marker_m, corrs[k].marker_m];
            for pose in solve_p3p(&pts, &[ri, rj, rk]) {
                let (count, cost) = score(corrs, camera, &pose, params.threshold_px);
                let better = match best {
                    None => true,
                    Some((bc, bcost, _)) => count > *bc || (count == *bc && cost < *bcost),
                };
                if better {
                    *best = Some((count, cost, pose));
                }
            }
        };
    if n <= params.exhaustive_up_to {
        for i in 0..n {
            for j in i + 1..n {
                for k in j + 1..n {
                    try_triple(i, j, k, &mut best);
                }
            }
        }
    } else {
        let mut rng = SplitMix64::new(params.seed);
        let mut needed = params.max_iterations;
        let mut it = 0;
        while it < needed.min(params.max_iterations) {
            it += 1;
            let i = rng.below(n);
            let j = rng.below(n);
            let k = rng.below(n);
            if i == j || j == k || i == k {
                continue;
            }
            try_triple(i, j, k, &mut best);
            if let Some((count, _, _)) = best {
                let w = count as f64 / n as f64;
                let miss = 1.0 - w * w * w;
                if miss <= 1e-12 {
                    break;
                }
                let need = ((1.0 - params.confidence).ln() / miss.ln()).ceil();
                if need.is_finite() && need >= 0.0 {
                    needed = need as usize;
                }
            }
        }
    }
    let Some((count, _, pose)) = best else {
        return Ok(None);
    };
    if count < params.min_inliers.max(4) {
        return Ok(None);
    }
    // Refine on the inliers, then re-select them with the refined pose and refine once more.
    let mut pose = pose;
    let mut mask = vec![false; n];
    let mut estimate = None;
    for _ in 0..2 {
        let t2 = params.threshold_px * params.threshold_px;
        for (m, c) in mask.iter_mut().zip(corrs) {
            *m = camera
                .project(&pose.apply(&c.marker_m))
                .is_some_and(|uv| (uv - c.image_px).norm_squared() < t2);
        }
        let inl: Vec<Correspondence> = corrs
            .iter()
            .zip(&mask)
            .filter(|(_, &m)| m)
            .map(|(c, _)| *c)
            .collect();
        if inl.len() < params.min_inliers.max(4) {
            return Ok(None);
        }
        let e = refine_lm(&inl, camera, &pose, lm_params);
        pose = e.marker_to_camera;
        estimate = Some(e);
    }
    Ok(estimate.map(|estimate| RansacResult {
        estimate,
        inliers: mask,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::test_support::*;
    use nalgebra::Vector2;

    fn cloud(n: usize) -> Vec<Vector3<f64>> {
        let mut rng = SplitMix64::new(3);
        (0..n)
            .map(|_| {
                Vector3::new(
                    rng.range(-0.5, 0.5),
                    rng.range(-0.5, 0.5),
                    rng.range(-0.1, 0.1),
                )
            })
            .collect()
    }

    #[test]
    fn finds_the_pose_despite_outliers() {
        let cam = Camera::from_hfov(1280, 720, 94.0).unwrap();
        for n in [6, 30] {
            let truth = pose(3.0, 30.0, 120.0, Vector2::new(0.1, 0.0));
            let mut corrs = project_all(&cloud(n), &cam, &truth);
            let outliers = n / 3;
            for c in corrs.iter_mut().take(outliers) {
                c.image_px += Vector2::new(40.0, -25.0);
            }
            let res = solve_ransac(&corrs, &cam, &RansacParams::default(), &LmParams::default())
                .unwrap()
                .expect("pose found");
            assert_eq!(
                res.inliers.iter().filter(|&&m| m).count(),
                n - outliers,
                "n={n}"
            );
            assert!(res.inliers[..outliers].iter().all(|&m| !m));
            assert!((res.estimate.marker_to_camera.translation - truth.translation).norm() < 1e-8);
        }
    }

    #[test]
    fn too_few_points_is_an_error() {
        let cam = Camera::from_hfov(640, 480, 60.0).unwrap();
        let c = Correspondence {
            marker_m: Vector3::zeros(),
            image_px: Vector2::zeros(),
        };
        assert!(solve_ransac(
            &[c; 3],
            &cam,
            &RansacParams::default(),
            &LmParams::default()
        )
        .is_err());
    }
}
