//! Camera calibration from chessboard photos: what papers 000 and 001 did with OpenCV's
//! `calibrateCamera`, in pure Rust.
//!
//! 1. [`chessboard`]: inner corners of the board in each photo, ordered, sub-pixel;
//! 2. [`zhang`]: closed-form intrinsics from the views' homographies, then each view's pose;
//! 3. [`bundle`]: Levenberg–Marquardt over intrinsics, lens coefficients and poses;
//! 4. [`calibrate`] puts them together and judges the result: RMS reprojection error overall
//!    and per view, the intrinsics' standard deviations, and warnings when the views do not
//!    constrain the model (too few, all nearly fronto-parallel, corners not covering the image).

pub mod bundle;
pub mod chessboard;
pub mod zhang;

use nalgebra::{Vector2, Vector3};

use crate::geometry::{Camera, CameraError};
use crate::pose::homography::fit_homography;
pub use bundle::{BundleOptions, Intrinsics, LensModel, ViewPose, INTRINSIC_SLOTS};
pub use chessboard::{BoardMiss, BoardSize, ChessboardDetector};

/// Fewest views a calibration accepts.
pub const MIN_VIEWS: usize = 3;
/// Fewer views than this get a warning.
pub const RECOMMENDED_VIEWS: usize = 8;
/// When no view is tilted more than this (degrees) from fronto-parallel, the focal length is
/// poorly constrained.
pub const MIN_TILT_DEG: f64 = 20.0;
/// Coverage grid over the image (columns × rows of cells).
pub const COVERAGE_GRID: (usize, usize) = (8, 6);
/// Warn when corners fall in fewer than this fraction of the coverage cells.
pub const MIN_COVERAGE: f64 = 0.5;

/// What to calibrate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationOptions {
    /// Inner corners of the board.
    pub board: BoardSize,
    /// Side of one square in metres.
    pub square_m: f64,
    /// Lens model.
    pub model: LensModel,
    /// Keep the principal point at the image centre.
    pub fix_principal_point: bool,
    /// Keep the tangential coefficients at zero (`plumb_bob`).
    pub zero_tangential: bool,
    /// Keep k3 at zero (`plumb_bob`).
    pub fix_k3: bool,
}

/// One photo's detected corners, in board order.
#[derive(Clone, Debug)]
pub struct ViewInput {
    /// Name for reports (the file name).
    pub name: String,
    /// The board's inner corners in pixels.
    pub corners: Vec<Vector2<f64>>,
}

/// A calibrated view.
#[derive(Clone, Debug)]
pub struct ViewResult {
    /// Name from the input.
    pub name: String,
    /// RMS reprojection error of this view's corners.
    pub rms_px: f64,
    /// Angle between the board's normal and the optical axis.
    pub tilt_deg: f64,
    /// Distance from the camera to the board's first corner (metres).
    pub distance_m: f64,
    /// The detected corners.
    pub corners: Vec<Vector2<f64>>,
    /// The corners reprojected through the calibrated camera.
    pub projected: Vec<Vector2<f64>>,
    /// Board-to-camera pose.
    pub pose: ViewPose,
}

/// A calibration and its diagnostics.
#[derive(Clone, Debug)]
pub struct Calibration {
    /// The calibrated camera.
    pub camera: Camera,
    /// The same as an intrinsics vector.
    pub intrinsics: Intrinsics,
    /// Standard deviation of each intrinsic slot (zero for fixed ones).
    pub std_dev: [f64; INTRINSIC_SLOTS],
    /// RMS reprojection error over all corners (OpenCV's `calibrateCamera` return value).
    pub rms_px: f64,
    /// Per view.
    pub views: Vec<ViewResult>,
    /// Fraction of the coverage grid's cells holding at least one corner.
    pub coverage: f64,
    /// Levenberg–Marquardt iterations.
    pub iterations: usize,
    /// Why the result may not be trustworthy, in words for the user.
    pub warnings: Vec<String>,
}

/// Why no calibration was computed.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// Not enough views with a board.
    #[error("a calibration needs the board in at least {MIN_VIEWS} photos, found it in {0}")]
    TooFewViews(usize),
    /// A view's corner count differs from the board's.
    #[error("view {name} has {got} corners, the {board} board has {want}")]
    CornerCount {
        /// The view.
        name: String,
        /// Its corners.
        got: usize,
        /// The board's.
        want: usize,
        /// The board.
        board: BoardSize,
    },
    /// The square size is not a positive number.
    #[error("the square size must be positive, got {0} m")]
    BadSquare(f64),
    /// The closed-form initialisation found no plausible camera.
    #[error(
        "no plausible initial camera from these views (are they all taken from the same angle?)"
    )]
    Initialisation,
    /// The optimisation put the board behind the camera.
    #[error("the optimisation diverged (views may be mislabelled or the board size wrong)")]
    Diverged,
    /// The result is not a valid camera.
    #[error(transparent)]
    Camera(#[from] CameraError),
}

/// The board's inner corners in its own frame: x along a row, y down the columns, z = 0,
/// in the order [`ChessboardDetector::detect`] returns them.
pub fn board_points(board: BoardSize, square_m: f64) -> Vec<Vector3<f64>> {
    (0..board.rows)
        .flat_map(|y| {
            (0..board.cols)
                .map(move |x| Vector3::new(x as f64 * square_m, y as f64 * square_m, 0.0))
        })
        .collect()
}

/// Calibrates a camera of `width` × `height` pixels from the views' corners.
pub fn calibrate(
    views: &[ViewInput],
    width: usize,
    height: usize,
    options: &CalibrationOptions,
) -> Result<Calibration, CalibrationError> {
    if !(options.square_m.is_finite() && options.square_m > 0.0) {
        return Err(CalibrationError::BadSquare(options.square_m));
    }
    if views.len() < MIN_VIEWS {
        return Err(CalibrationError::TooFewViews(views.len()));
    }
    let want = options.board.corners();
    if let Some(v) = views.iter().find(|v| v.corners.len() != want) {
        return Err(CalibrationError::CornerCount {
            name: v.name.clone(),
            got: v.corners.len(),
            want,
            board: options.board,
        });
    }
    let board = board_points(options.board, options.square_m);
    let board_2d: Vec<Vector2<f64>> = board.iter().map(|p| p.xy()).collect();
    let homographies = views
        .iter()
        .map(|v| fit_homography(&board_2d, &v.corners))
        .collect::<Option<Vec<_>>>()
        .ok_or(CalibrationError::Initialisation)?;
    let centre = (0.5 * (width as f64 - 1.0), 0.5 * (height as f64 - 1.0));
    let fixed_pp = options.fix_principal_point.then_some(centre);
    let k = zhang::initial_intrinsics(&homographies, width, height, fixed_pp)
        .ok_or(CalibrationError::Initialisation)?;
    let poses = homographies
        .iter()
        .map(|h| {
            zhang::pose_from_homography(&k, h).map(|(rotation, translation)| ViewPose {
                rotation,
                translation,
            })
        })
        .collect::<Option<Vec<_>>>()
        .ok_or(CalibrationError::Initialisation)?;
    let observations: Vec<Vec<Vector2<f64>>> = views.iter().map(|v| v.corners.clone()).collect();
    let initial = Intrinsics {
        model: options.model,
        values: [k.fx, k.fy, k.cx, k.cy, 0.0, 0.0, 0.0, 0.0, 0.0],
    };
    let bundle_options = BundleOptions {
        fix_principal_point: options.fix_principal_point,
        zero_tangential: options.zero_tangential,
        fix_k3: options.fix_k3,
        ..BundleOptions::default()
    };
    let result = bundle::adjust(initial, poses, &board, &observations, &bundle_options)
        .ok_or(CalibrationError::Diverged)?;
    let v = &result.intrinsics.values;
    let camera = Camera::new(
        width,
        height,
        v[0],
        v[1],
        v[2],
        v[3],
        result.intrinsics.distortion(),
    )?;
    let mut view_results = Vec::with_capacity(views.len());
    for (input, pose) in views.iter().zip(&result.poses) {
        let projected: Vec<Vector2<f64>> = board
            .iter()
            .map(|x| {
                let p = pose.rotation * x + pose.translation;
                result
                    .intrinsics
                    .project(&p)
                    .map_or(Vector2::repeat(f64::NAN), |(uv, _, _)| uv)
            })
            .collect();
        let sse: f64 = projected
            .iter()
            .zip(&input.corners)
            .map(|(p, c)| (p - c).norm_squared())
            .sum();
        let normal = pose.rotation * Vector3::z();
        view_results.push(ViewResult {
            name: input.name.clone(),
            rms_px: (sse / want as f64).sqrt(),
            tilt_deg: normal.z.abs().clamp(0.0, 1.0).acos().to_degrees(),
            distance_m: pose.translation.norm(),
            corners: input.corners.clone(),
            projected,
            pose: pose.clone(),
        });
    }
    let coverage = coverage(views, width, height);
    let warnings = judge(&view_results, coverage, &result);
    Ok(Calibration {
        camera,
        intrinsics: result.intrinsics,
        std_dev: result.std_dev,
        rms_px: result.rms_px,
        views: view_results,
        coverage,
        iterations: result.iterations,
        warnings,
    })
}

/// Fraction of [`COVERAGE_GRID`] cells that hold at least one corner of any view.
fn coverage(views: &[ViewInput], width: usize, height: usize) -> f64 {
    let (gc, gr) = COVERAGE_GRID;
    let mut hit = vec![false; gc * gr];
    for c in views.iter().flat_map(|v| &v.corners) {
        let i = ((c.x / width as f64) * gc as f64).floor();
        let j = ((c.y / height as f64) * gr as f64).floor();
        if i >= 0.0 && j >= 0.0 && (i as usize) < gc && (j as usize) < gr {
            hit[j as usize * gc + i as usize] = true;
        }
    }
    hit.iter().filter(|&&h| h).count() as f64 / hit.len() as f64
}

fn judge(views: &[ViewResult], coverage: f64, result: &bundle::BundleResult) -> Vec<String> {
    let mut warnings = Vec::new();
    if views.len() < RECOMMENDED_VIEWS {
        warnings.push(format!(
            "only {} views: 10 to 20 photos from different angles and distances constrain the model well",
            views.len()
        ));
    }
    let max_tilt = views.iter().map(|v| v.tilt_deg).fold(0.0, f64::max);
    if max_tilt < MIN_TILT_DEG {
        warnings.push(format!(
            "every view is within {max_tilt:.0}° of fronto-parallel: the focal length is poorly \
             constrained; tilt the board 30–50° in some photos"
        ));
    }
    if coverage < MIN_COVERAGE {
        warnings.push(format!(
            "the corners cover {:.0}% of the image: the lens distortion is poorly constrained where \
             there are none; move the board into the corners and edges of the image",
            100.0 * coverage
        ));
    }
    let v = &result.intrinsics.values;
    let rel = (result.std_dev[0] / v[0]).max(result.std_dev[1] / v[1]);
    if rel > 0.01 {
        warnings.push(format!(
            "the focal length is uncertain by ±{:.1}% (one standard deviation)",
            100.0 * rel
        ));
    }
    let mut errors: Vec<f64> = views.iter().map(|v| v.rms_px).collect();
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    for view in views {
        if view.rms_px > 3.0 * median && view.rms_px > 0.5 {
            warnings.push(format!(
                "{} reprojects with {:.2} px RMS against a median of {:.2} px: blurred, or \
                 corners misdetected; consider removing it",
                view.name, view.rms_px, median
            ));
        }
    }
    warnings
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Distortion;
    use crate::random::SplitMix64;
    use nalgebra::Rotation3;

    /// Views of a 9×6 board of 25 mm squares from varied poses, projected through `camera`
    /// with Gaussian noise of `sigma` px.
    fn synthetic_views(camera: &Camera, count: usize, sigma: f64, seed: u64) -> Vec<ViewInput> {
        let board = BoardSize { cols: 9, rows: 6 };
        let pts = board_points(board, 0.025);
        let centre = Vector3::new(0.1, 0.0625, 0.0);
        let mut rng = SplitMix64::new(seed);
        let mut views = Vec::new();
        while views.len() < count {
            let rot = Rotation3::from_euler_angles(
                rng.range(-0.7, 0.7),
                rng.range(-0.7, 0.7),
                rng.range(-3.1, 3.1),
            );
            let t = Vector3::new(
                rng.range(-0.08, 0.08),
                rng.range(-0.06, 0.06),
                rng.range(0.3, 0.6),
            ) - rot * centre;
            let corners: Option<Vec<Vector2<f64>>> = pts
                .iter()
                .map(|p| {
                    camera
                        .project(&(rot * p + t))
                        .filter(|uv| camera.contains(*uv))
                        .map(|uv| uv + Vector2::new(rng.gaussian(), rng.gaussian()) * sigma)
                })
                .collect();
            if let Some(corners) = corners {
                views.push(ViewInput {
                    name: format!("view{}", views.len()),
                    corners,
                });
            }
        }
        views
    }

    fn options(model: LensModel) -> CalibrationOptions {
        CalibrationOptions {
            board: BoardSize { cols: 9, rows: 6 },
            square_m: 0.025,
            model,
            fix_principal_point: false,
            zero_tangential: false,
            fix_k3: false,
        }
    }

    #[test]
    fn recovers_a_plumb_bob_camera_from_noisy_views() {
        let truth = Camera::new(
            640,
            480,
            540.0,
            538.0,
            330.0,
            236.0,
            Distortion::PlumbBob {
                k1: -0.27,
                k2: 0.08,
                p1: 0.001,
                p2: -0.0005,
                k3: 0.0,
            },
        )
        .expect("camera");
        let views = synthetic_views(&truth, 15, 0.1, 5);
        let cal = calibrate(&views, 640, 480, &options(LensModel::PlumbBob)).expect("calibration");
        let c = &cal.camera;
        assert!((c.fx() / truth.fx() - 1.0).abs() < 0.003, "fx {}", c.fx());
        assert!((c.fy() / truth.fy() - 1.0).abs() < 0.003, "fy {}", c.fy());
        assert!((c.cx() - truth.cx()).abs() < 1.5, "cx {}", c.cx());
        assert!((c.cy() - truth.cy()).abs() < 1.5, "cy {}", c.cy());
        // The noise is 0.1 px per axis: the RMS of a 2-D residual is about √2·0.1 less the
        // parameters' share.
        assert!(cal.rms_px > 0.1 && cal.rms_px < 0.16, "rms {}", cal.rms_px);
        // Projection agrees with the truth where the views have corners, to the noise's effect
        // on focal length and principal point (σ ≈ 0.6 px each here).
        for &(u, v) in &[
            (160.0, 120.0),
            (480.0, 120.0),
            (320.0, 240.0),
            (480.0, 360.0),
        ] {
            let ray = truth.unproject(Vector2::new(u, v)).expect("ray");
            let uv = c.project(&ray).expect("projects");
            assert!(
                (uv - Vector2::new(u, v)).norm() < 0.6,
                "({u}, {v}) → {uv:?}"
            );
        }
        assert!(cal.warnings.is_empty(), "{:?}", cal.warnings);
    }

    #[test]
    fn recovers_an_equidistant_fisheye() {
        let truth = Camera::new(
            1280,
            1024,
            420.0,
            420.0,
            640.0,
            512.0,
            Distortion::Equidistant {
                k1: -0.02,
                k2: 0.01,
                k3: -0.002,
                k4: 0.0,
            },
        )
        .expect("camera");
        let views = synthetic_views(&truth, 15, 0.1, 9);
        let cal =
            calibrate(&views, 1280, 1024, &options(LensModel::Equidistant)).expect("calibration");
        let c = &cal.camera;
        assert!((c.fx() / truth.fx() - 1.0).abs() < 0.005, "fx {}", c.fx());
        assert!((c.cx() - truth.cx()).abs() < 2.0, "cx {}", c.cx());
        assert!(cal.rms_px < 0.16, "rms {}", cal.rms_px);
        assert_eq!(c.distortion().model_name(), "equidistant");
    }

    #[test]
    fn fixed_principal_point_and_zero_tangential_are_kept() {
        let truth = Camera::from_hfov(640, 480, 70.0).expect("camera");
        let views = synthetic_views(&truth, 10, 0.05, 2);
        let mut opt = options(LensModel::PlumbBob);
        opt.fix_principal_point = true;
        opt.zero_tangential = true;
        let cal = calibrate(&views, 640, 480, &opt).expect("calibration");
        assert_eq!((cal.camera.cx(), cal.camera.cy()), (319.5, 239.5));
        let d = cal.camera.distortion().coefficients();
        assert_eq!((d[2], d[3]), (0.0, 0.0));
        assert_eq!(cal.std_dev[2], 0.0);
    }

    #[test]
    fn warns_about_fronto_parallel_and_few_views() {
        let truth = Camera::from_hfov(640, 480, 70.0).expect("camera");
        let board = BoardSize { cols: 9, rows: 6 };
        let pts = board_points(board, 0.025);
        let views: Vec<ViewInput> = (0..4)
            .map(|i| {
                let rot = Rotation3::from_euler_angles(0.02 * i as f64, -0.03, 0.4 * i as f64);
                let t = Vector3::new(-0.1, -0.06, 0.4 + 0.05 * i as f64);
                ViewInput {
                    name: format!("v{i}"),
                    corners: pts
                        .iter()
                        .map(|p| truth.project(&(rot * p + t)).expect("visible"))
                        .collect(),
                }
            })
            .collect();
        let cal = calibrate(&views, 640, 480, &options(LensModel::PlumbBob)).expect("calibration");
        let all = cal.warnings.join("\n");
        assert!(all.contains("only 4 views"), "{all}");
        assert!(all.contains("fronto-parallel"), "{all}");
        assert!(all.contains("cover"), "{all}");
    }

    #[test]
    fn refuses_too_few_views_and_wrong_counts() {
        let views = vec![
            ViewInput {
                name: "a".into(),
                corners: vec![Vector2::zeros(); 54],
            };
            2
        ];
        assert!(matches!(
            calibrate(&views, 640, 480, &options(LensModel::PlumbBob)),
            Err(CalibrationError::TooFewViews(2))
        ));
        let mut three = vec![views[0].clone(); 3];
        three[1].corners.pop();
        assert!(matches!(
            calibrate(&three, 640, 480, &options(LensModel::PlumbBob)),
            Err(CalibrationError::CornerCount { got: 53, .. })
        ));
    }
}
