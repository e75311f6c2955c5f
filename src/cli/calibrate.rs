//! `touchdown calibrate`: camera calibration from chessboard photos.
//!
//! Photos that cannot be read, have another size than the first readable one, or show no
//! complete board are listed with the reason and skipped; the calibration uses the rest. No
//! board in any photo, or fewer than [`MIN_VIEWS`], stops with a message (status 2).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;
use rayon::prelude::*;
use serde::Serialize;

use crate::calibration::{
    calibrate, BoardMiss, BoardSize, Calibration, CalibrationOptions, ChessboardDetector,
    LensModel, ViewInput, MIN_VIEWS,
};
use crate::error::Error;
use crate::image::draw::{draw_circle, draw_cross, draw_line};
use crate::image::{load_gray, save_rgb, GrayImage, RgbImage};
use crate::io::frames::{expand_inputs, InputItem};
use crate::io::{write_camera, write_camera_opencv};

#[derive(Debug, Args)]
pub(crate) struct CalibrateArgs {
    /// Inner corners of the board, COLSxROWS (a board of 10×7 squares has 9x6).
    #[arg(long, value_name = "COLSxROWS")]
    chessboard: BoardSize,
    /// Side of one square in metres, as printed (measure it).
    #[arg(long)]
    square_m: f64,
    /// Lens model to estimate.
    #[arg(long, value_enum, default_value = "plumb_bob")]
    model: LensModel,
    /// Keep the principal point at the image centre.
    #[arg(long)]
    fix_principal_point: bool,
    /// Keep the tangential coefficients p1, p2 at zero (plumb_bob).
    #[arg(long)]
    zero_tangential: bool,
    /// Keep k3 at zero (plumb_bob; OpenCV's CALIB_FIX_K3), for lenses with little distortion.
    #[arg(long)]
    fix_k3: bool,
    /// ROS camera_info YAML to write (what `touchdown detect --camera` reads).
    #[arg(short, long)]
    output: PathBuf,
    /// Also write the camera in OpenCV's FileStorage YAML.
    #[arg(long, value_name = "PATH")]
    opencv_yaml: Option<PathBuf>,
    /// Draw each photo's detected corners and residuals (×20) into this folder.
    #[arg(long, value_name = "DIR")]
    plots: Option<PathBuf>,
    /// Camera name in the YAML file.
    #[arg(long, default_value = "camera")]
    name: String,
    /// Print the report as JSON instead of text.
    #[arg(long)]
    json: bool,
    /// Chessboard photos, or folders of them.
    #[arg(required = true)]
    images: Vec<PathBuf>,
}

/// The JSON report.
#[derive(Debug, Serialize)]
struct Report {
    board: String,
    square_m: f64,
    model: LensModel,
    image_width: usize,
    image_height: usize,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    distortion_coefficients: Vec<f64>,
    std_dev_fx_fy_cx_cy: [f64; 4],
    std_dev_distortion: Vec<f64>,
    rms_px: f64,
    coverage: f64,
    iterations: usize,
    views: Vec<ViewReport>,
    rejected: Vec<Rejected>,
    warnings: Vec<String>,
}

#[derive(Debug, Serialize)]
struct ViewReport {
    file: String,
    rms_px: f64,
    tilt_deg: f64,
    distance_m: f64,
    corners_px: Vec<[f64; 2]>,
}

#[derive(Clone, Debug, Serialize)]
struct Rejected {
    file: String,
    reason: String,
}

fn file_name(p: &Path) -> String {
    p.file_name().map_or_else(
        || p.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// What became of one photo.
enum Outcome {
    Board {
        path: PathBuf,
        size: (usize, usize),
        corners: Vec<nalgebra::Vector2<f64>>,
    },
    Rejected(Rejected, Option<BoardMiss>),
}

fn examine(path: &Path, detector: &mut ChessboardDetector) -> Outcome {
    let reject = |reason: String, miss| {
        Outcome::Rejected(
            Rejected {
                file: file_name(path),
                reason,
            },
            miss,
        )
    };
    let image = match load_gray(path) {
        Ok(img) => img,
        Err(e) => return reject(e.to_string(), None),
    };
    match detector.detect(&image.view()) {
        Ok(corners) => Outcome::Board {
            path: path.to_owned(),
            size: (image.width(), image.height()),
            corners,
        },
        Err(miss) => reject(miss.to_string(), Some(miss)),
    }
}

pub(crate) fn run(a: &CalibrateArgs) -> Result<ExitCode, Error> {
    super::positive("square-m", a.square_m)?;
    let mut paths = Vec::new();
    let mut rejected = Vec::new();
    for item in expand_inputs(&a.images) {
        match item {
            InputItem::Image(p) => paths.push(p),
            InputItem::Video(p) => rejected.push(Rejected {
                file: file_name(&p),
                reason: "a video; calibrate takes still photos (extract frames with ffmpeg)".into(),
            }),
            InputItem::Unreadable(p, why) => rejected.push(Rejected {
                file: file_name(&p),
                reason: why,
            }),
        }
    }
    let inputs = paths.len() + rejected.len();
    // Corner detection is independent per photo: one detector per worker thread.
    let outcomes: Vec<Outcome> = paths
        .par_iter()
        .map_init(
            || ChessboardDetector::new(a.chessboard),
            |det, p| examine(p, det),
        )
        .collect();
    let mut views = Vec::new();
    let mut used_paths = Vec::new();
    let mut size = None;
    let mut other_sizes = Vec::new();
    for outcome in outcomes {
        match outcome {
            Outcome::Board {
                path,
                size: s,
                corners,
            } => {
                let first = *size.get_or_insert(s);
                if s != first {
                    rejected.push(Rejected {
                        file: file_name(&path),
                        reason: format!(
                            "{}×{} pixels, but the first photo is {}×{}: one calibration is for one camera mode",
                            s.0, s.1, first.0, first.1
                        ),
                    });
                    continue;
                }
                views.push(ViewInput {
                    name: file_name(&path),
                    corners,
                });
                used_paths.push(path);
            }
            Outcome::Rejected(r, miss) => {
                if let Some(BoardMiss::OtherSize(s)) = miss {
                    other_sizes.push(s);
                }
                rejected.push(r);
            }
        }
    }
    if views.is_empty() {
        let mut msg = format!(
            "no complete {} chessboard (inner corners) in any of the {} inputs",
            a.chessboard, inputs
        );
        // The size most photos agree on.
        let mut best: Option<(BoardSize, usize)> = None;
        for s in &other_sizes {
            let n = other_sizes.iter().filter(|t| *t == s).count();
            if best.is_none_or(|(_, m)| n > m) {
                best = Some((*s, n));
            }
        }
        if let Some((s, n)) = best {
            msg += &format!("; {n} of them show a complete {s} board: try --chessboard {s}");
        } else if let Some(r) = rejected.first() {
            msg += &format!(" (first: {}: {})", r.file, r.reason);
        }
        return Err(Error::Usage(msg));
    }
    if views.len() < MIN_VIEWS {
        return Err(Error::Usage(format!(
            "the board was found in {} photo(s); a calibration needs at least {MIN_VIEWS} (rejected: {})",
            views.len(),
            rejected
                .iter()
                .map(|r| format!("{}: {}", r.file, r.reason))
                .collect::<Vec<_>>()
                .join("; ")
        )));
    }
    let (width, height) = size.expect("a view sets the size");
    let options = CalibrationOptions {
        board: a.chessboard,
        square_m: a.square_m,
        model: a.model,
        fix_principal_point: a.fix_principal_point,
        zero_tangential: a.zero_tangential,
        fix_k3: a.fix_k3,
    };
    let cal = calibrate(&views, width, height, &options)?;
    write_camera(&a.output, &cal.camera, &a.name)?;
    if let Some(p) = &a.opencv_yaml {
        write_camera_opencv(p, &cal.camera)?;
    }
    if let Some(dir) = &a.plots {
        std::fs::create_dir_all(dir).map_err(|e| Error::io("cannot create folder", dir, e))?;
        for (view, path) in cal.views.iter().zip(&used_paths) {
            let image = load_gray(path)?;
            let out = dir.join(format!("{}.png", file_name(path)));
            save_rgb(&out, &plot_view(&image, view, a.chessboard.cols))?;
        }
    }
    let report = make_report(a, &cal, rejected, width, height);
    let text = if a.json {
        serde_json::to_string_pretty(&report)
            .map_err(|e| Error::io("cannot write", "stdout", e.into()))?
            + "\n"
    } else {
        text_report(a, &report)
    };
    std::io::stdout()
        .lock()
        .write_all(text.as_bytes())
        .map_err(|e| Error::io("cannot write", "stdout", e))?;
    Ok(ExitCode::SUCCESS)
}

fn make_report(
    a: &CalibrateArgs,
    cal: &Calibration,
    rejected: Vec<Rejected>,
    width: usize,
    height: usize,
) -> Report {
    let v = &cal.intrinsics.values;
    let n_coef = cal.camera.distortion().coefficients().len();
    Report {
        board: a.chessboard.to_string(),
        square_m: a.square_m,
        model: a.model,
        image_width: width,
        image_height: height,
        fx: v[0],
        fy: v[1],
        cx: v[2],
        cy: v[3],
        distortion_coefficients: cal.camera.distortion().coefficients(),
        std_dev_fx_fy_cx_cy: [
            cal.std_dev[0],
            cal.std_dev[1],
            cal.std_dev[2],
            cal.std_dev[3],
        ],
        std_dev_distortion: cal.std_dev[4..4 + n_coef].to_vec(),
        rms_px: cal.rms_px,
        coverage: cal.coverage,
        iterations: cal.iterations,
        views: cal
            .views
            .iter()
            .map(|v| ViewReport {
                file: v.name.clone(),
                rms_px: v.rms_px,
                tilt_deg: v.tilt_deg,
                distance_m: v.distance_m,
                corners_px: v.corners.iter().map(|c| [c.x, c.y]).collect(),
            })
            .collect(),
        rejected,
        warnings: cal.warnings.clone(),
    }
}

fn text_report(a: &CalibrateArgs, r: &Report) -> String {
    let mut s = format!(
        "calibrated from {} of {} photos ({} board, {} mm squares, {} lens)\n",
        r.views.len(),
        r.views.len() + r.rejected.len(),
        r.board,
        r.square_m * 1000.0,
        match r.model {
            LensModel::PlumbBob => "plumb_bob",
            LensModel::Equidistant => "equidistant",
        }
    );
    s += &format!(
        "RMS reprojection error: {:.3} px ({} corners, {} iterations; corners cover {:.0}% of the image)\n",
        r.rms_px,
        r.views.len() * a.chessboard.corners(),
        r.iterations,
        100.0 * r.coverage
    );
    let sd = r.std_dev_fx_fy_cx_cy;
    s += &format!(
        "fx = {:.2} ± {:.2} px   fy = {:.2} ± {:.2} px\ncx = {:.2} ± {:.2} px   cy = {:.2} ± {:.2} px\n",
        r.fx, sd[0], r.fy, sd[1], r.cx, sd[2], r.cy, sd[3]
    );
    let names = match r.model {
        LensModel::PlumbBob => ["k1", "k2", "p1", "p2", "k3"].as_slice(),
        LensModel::Equidistant => ["k1", "k2", "k3", "k4"].as_slice(),
    };
    for ((n, c), e) in names
        .iter()
        .zip(&r.distortion_coefficients)
        .zip(&r.std_dev_distortion)
    {
        s += &format!("{n} = {c:+.6} ± {e:.6}\n");
    }
    s += "per photo (RMS, board tilt, distance):\n";
    for v in &r.views {
        s += &format!(
            "  {:<24} {:.3} px  {:>4.1}°  {:.3} m\n",
            v.file, v.rms_px, v.tilt_deg, v.distance_m
        );
    }
    if !r.rejected.is_empty() {
        s += "rejected:\n";
        for x in &r.rejected {
            s += &format!("  {}: {}\n", x.file, x.reason);
        }
    }
    for w in &r.warnings {
        s += &format!("warning: {w}\n");
    }
    s += &format!("wrote {}\n", a.output.display());
    if let Some(p) = &a.opencv_yaml {
        s += &format!("wrote {}\n", p.display());
    }
    s
}

/// The photo in gray with the detected corners (green, the first one circled in blue, rows
/// joined in yellow) and each residual, detected → reprojected, magnified 20× (red).
fn plot_view(image: &GrayImage, view: &crate::calibration::ViewResult, cols: usize) -> RgbImage {
    const GAIN: f64 = 20.0;
    let mut out = RgbImage::from_fn(image.width(), image.height(), |c, r| {
        let g = image.view().at(c, r) / 2 + 64;
        [g, g, g]
    });
    for row in view.corners.chunks(cols.max(1)) {
        for pair in row.windows(2) {
            draw_line(
                &mut out,
                (pair[0].x, pair[0].y),
                (pair[1].x, pair[1].y),
                [200, 200, 0],
            );
        }
    }
    for (c, p) in view.corners.iter().zip(&view.projected) {
        draw_cross(&mut out, (c.x, c.y), 3.0, [0, 220, 0]);
        let tip = c + (p - c) * GAIN;
        draw_line(&mut out, (c.x, c.y), (tip.x, tip.y), [255, 40, 40]);
    }
    if let Some(first) = view.corners.first() {
        draw_circle(&mut out, (first.x, first.y), 6.0, [60, 120, 255]);
    }
    out
}
