//! `touchdown eval --plots DIR`: pictures of a run against its ground truth.
//!
//! - `errors.png`: per frame, the centre location error (px) and the position error (% of range)
//!   of the raw detections (orange) and the filtered pose (blue), as paper 001's figs. 12–13;
//! - `trajectory.png`: the camera's position in the marker frame, true (gray) versus estimated
//!   (orange) and filtered (blue), seen from above and as altitude per frame, as paper 002's
//!   fig. 6;
//! - `timeline.png`: one column per frame: true positive (green), false positive (red), missed
//!   (orange), correctly empty (gray), and below it whether the filtered pose was valid.

use std::path::Path;

use nalgebra::Vector3;

use std::collections::HashMap;

use super::{center_error, pose_of, TP_RADIUS_DIVISOR};
use crate::image::draw::{draw_circle, draw_line, draw_text};
use crate::image::{save_rgb, ImageIoError, Rgb, RgbImage};
use crate::io::{DetectRecord, GtRecord};

const W: usize = 900;
const H: usize = 360;
const MARGIN: f64 = 50.0;
const RAW: Rgb = [240, 140, 20];
const FILTERED: Rgb = [40, 110, 255];
const TRUTH: Rgb = [120, 120, 120];
const AXES: Rgb = [30, 30, 30];

/// One frame's numbers.
struct Row {
    frame: usize,
    present: bool,
    detected: bool,
    hit: bool,
    cle: Option<f64>,
    pos_pct: Option<f64>,
    fpos_pct: Option<f64>,
    truth_cam: Option<Vector3<f64>>,
    raw_cam: Option<Vector3<f64>>,
    filt_cam: Option<Vector3<f64>>,
    filt_valid: bool,
}

fn rows(gt: &[GtRecord], pred: &[DetectRecord]) -> Vec<Row> {
    let by_frame: HashMap<usize, &DetectRecord> = pred.iter().map(|p| (p.frame, p)).collect();
    let mut out: Vec<Row> = gt
        .iter()
        .map(|g| {
            let p = by_frame.get(&g.frame).copied();
            let truth = pose_of(&g.rvec, &g.tvec);
            let raw = p.and_then(|p| {
                if p.detected {
                    pose_of(&p.rvec, &p.tvec)
                } else {
                    None
                }
            });
            let filt = p
                .and_then(|p| p.filtered.as_ref())
                .filter(|f| f.valid)
                .and_then(|f| pose_of(&f.rvec, &f.tvec));
            let cle = p.and_then(|p| if p.detected { center_error(g, p) } else { None });
            let hit = cle.is_some_and(|d| g.detected && d <= g.marker_diag_px / TP_RADIUS_DIVISOR);
            let pct = |est: Option<crate::geometry::MarkerToCamera>| {
                est.zip(truth).map(|(e, t)| {
                    100.0 * (e.translation - t.translation).norm() / t.range_m().max(1e-9)
                })
            };
            Row {
                frame: g.frame,
                present: g.detected,
                detected: p.is_some_and(|p| p.detected),
                hit,
                cle: if hit { cle } else { None },
                pos_pct: if hit { pct(raw) } else { None },
                fpos_pct: if g.detected { pct(filt) } else { None },
                truth_cam: truth.map(|t| t.camera_position_m()),
                raw_cam: if hit {
                    raw.map(|r| r.camera_position_m())
                } else {
                    None
                },
                filt_cam: filt.map(|f| f.camera_position_m()),
                filt_valid: filt.is_some(),
            }
        })
        .collect();
    out.sort_by_key(|r| r.frame);
    out
}

/// A plot panel: maps data coordinates into a pixel rectangle.
struct Panel {
    x0: f64,
    y0: f64,
    w: f64,
    h: f64,
    xr: (f64, f64),
    yr: (f64, f64),
}

impl Panel {
    /// Pixel of data point (x, y), clamped to the panel (values off the scale sit on its edge).
    fn px(&self, x: f64, y: f64) -> (f64, f64) {
        let fx = ((x - self.xr.0) / (self.xr.1 - self.xr.0).max(1e-12)).clamp(0.0, 1.0);
        let fy = ((y - self.yr.0) / (self.yr.1 - self.yr.0).max(1e-12)).clamp(0.0, 1.0);
        (self.x0 + fx * self.w, self.y0 + self.h - fy * self.h)
    }

    fn frame(&self, img: &mut RgbImage, title: &str, x_label: &str, y_label: &str) {
        let (l, t, r, b) = (self.x0, self.y0, self.x0 + self.w, self.y0 + self.h);
        draw_line(img, (l, b), (r, b), AXES);
        draw_line(img, (l, t), (l, b), AXES);
        for k in 0..=4 {
            let fy = k as f64 / 4.0;
            let y = b - fy * self.h;
            draw_line(img, (l - 4.0, y), (l, y), AXES);
            let v = self.yr.0 + fy * (self.yr.1 - self.yr.0);
            draw_text(
                img,
                (l as i64 - 46, y as i64 - 3),
                &format!("{v:.2}"),
                1,
                [255, 255, 255],
            );
            let fx = k as f64 / 4.0;
            let x = l + fx * self.w;
            draw_line(img, (x, b), (x, b + 4.0), AXES);
            let v = self.xr.0 + fx * (self.xr.1 - self.xr.0);
            let label = if x_label == "frame" {
                format!("{v:.0}")
            } else {
                format!("{v:.2}")
            };
            draw_text(
                img,
                (x as i64 - 10, b as i64 + 8),
                &label,
                1,
                [255, 255, 255],
            );
        }
        draw_text(img, (l as i64, t as i64 - 16), title, 1, [255, 255, 255]);
        draw_text(
            img,
            (r as i64 - 6 * x_label.len() as i64, b as i64 + 22),
            x_label,
            1,
            [255, 255, 255],
        );
        draw_text(
            img,
            (l as i64 + 4, t as i64 + 2),
            y_label,
            1,
            [255, 255, 255],
        );
    }

    fn series(&self, img: &mut RgbImage, points: &[(f64, f64)], color: Rgb, dots: bool) {
        for w in points.windows(2) {
            draw_line(img, self.px(w[0].0, w[0].1), self.px(w[1].0, w[1].1), color);
        }
        if dots {
            for &(x, y) in points {
                draw_circle(img, self.px(x, y), 1.5, color);
            }
        }
    }
}

fn range_of(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
    if lo > hi {
        (0.0, 1.0)
    } else if (hi - lo) < 1e-9 {
        (lo - 0.5, hi + 0.5)
    } else {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    }
}

fn canvas() -> RgbImage {
    RgbImage::filled(W, H, [250, 250, 250])
}

/// Runs of consecutive frames with a value, so lines do not bridge gaps.
fn runs(rows: &[Row], f: impl Fn(&Row) -> Option<f64>) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut last: Option<usize> = None;
    for r in rows {
        if let Some(v) = f(r) {
            if last.is_none_or(|l| r.frame != l + 1) || out.is_empty() {
                out.push(Vec::new());
            }
            out.last_mut().expect("pushed").push((r.frame as f64, v));
            last = Some(r.frame);
        }
    }
    out
}

fn errors_plot(rows: &[Row]) -> RgbImage {
    let mut img = canvas();
    let frames = range_of(rows.iter().map(|r| r.frame as f64));
    let half = (W as f64 - 3.0 * MARGIN) / 2.0;
    let cle = Panel {
        x0: MARGIN + 10.0,
        y0: MARGIN,
        w: half - 10.0,
        h: H as f64 - 2.2 * MARGIN,
        xr: frames,
        yr: (0.0, range_of(rows.iter().filter_map(|r| r.cle)).1.max(0.01)),
    };
    cle.frame(&mut img, "centre location error px (raw)", "frame", "");
    for run in runs(rows, |r| r.cle) {
        cle.series(&mut img, &run, RAW, true);
    }
    let pct_hi = range_of(
        rows.iter()
            .filter_map(|r| r.pos_pct)
            .chain(rows.iter().filter_map(|r| r.fpos_pct)),
    )
    .1;
    let pos = Panel {
        x0: 2.0 * MARGIN + half + 10.0,
        yr: (0.0, pct_hi.max(0.01)),
        ..cle
    };
    pos.frame(
        &mut img,
        "position error % of range: raw, filtered",
        "frame",
        "",
    );
    for run in runs(rows, |r| r.pos_pct) {
        pos.series(&mut img, &run, RAW, true);
    }
    for run in runs(rows, |r| r.fpos_pct) {
        pos.series(&mut img, &run, FILTERED, false);
    }
    img
}

fn trajectory_plot(rows: &[Row]) -> RgbImage {
    let mut img = canvas();
    let xs = rows.iter().filter_map(|r| r.truth_cam.map(|p| p.x));
    let ys = rows.iter().filter_map(|r| r.truth_cam.map(|p| p.y));
    let (xr, yr) = (range_of(xs), range_of(ys));
    // Same scale on both axes of the top view.
    let span = (xr.1 - xr.0).max(yr.1 - yr.0);
    let (cx, cy) = (0.5 * (xr.0 + xr.1), 0.5 * (yr.0 + yr.1));
    let side = H as f64 - 2.2 * MARGIN;
    let top = Panel {
        x0: MARGIN + 10.0,
        y0: MARGIN,
        w: side,
        h: side,
        xr: (cx - 0.5 * span, cx + 0.5 * span),
        yr: (cy - 0.5 * span, cy + 0.5 * span),
    };
    top.frame(&mut img, "camera x, y in the marker frame, m", "x", "y");
    let pick = |f: &dyn Fn(&Row) -> Option<Vector3<f64>>,
                axes: &dyn Fn(Vector3<f64>) -> (f64, f64)| {
        rows.iter()
            .filter_map(|r| f(r).map(axes))
            .collect::<Vec<_>>()
    };
    let xy = |p: Vector3<f64>| (p.x, p.y);
    top.series(&mut img, &pick(&|r| r.truth_cam, &xy), TRUTH, false);
    for &(x, y) in &pick(&|r| r.raw_cam, &xy) {
        draw_circle(&mut img, top.px(x, y), 1.5, RAW);
    }
    // The filtered path in runs of consecutive valid frames (a gap is not a flight).
    let mut run: Vec<(f64, f64)> = Vec::new();
    let mut last = None;
    for r in rows {
        match r.filt_cam {
            Some(p) if last.is_none_or(|l: usize| r.frame == l + 1) => run.push(xy(p)),
            Some(p) => {
                top.series(&mut img, &run, FILTERED, false);
                run = vec![xy(p)];
            }
            None => continue,
        }
        last = Some(r.frame);
    }
    top.series(&mut img, &run, FILTERED, false);
    let frames = range_of(rows.iter().map(|r| r.frame as f64));
    let alt_range = range_of(rows.iter().filter_map(|r| r.truth_cam.map(|p| p.z)));
    let alt = Panel {
        x0: 2.0 * MARGIN + side + 30.0,
        y0: MARGIN,
        w: W as f64 - (3.0 * MARGIN + side + 30.0),
        h: side,
        xr: frames,
        yr: alt_range,
    };
    alt.frame(&mut img, "altitude m: truth, raw, filtered", "frame", "");
    let fz = |f: &dyn Fn(&Row) -> Option<Vector3<f64>>| {
        rows.iter()
            .filter_map(|r| f(r).map(|p| (r.frame as f64, p.z)))
            .collect::<Vec<_>>()
    };
    alt.series(&mut img, &fz(&|r| r.truth_cam), TRUTH, false);
    for &(x, y) in &fz(&|r| r.raw_cam) {
        draw_circle(&mut img, alt.px(x, y), 1.5, RAW);
    }
    for run in runs(rows, |r| r.filt_cam.map(|p| p.z)) {
        alt.series(&mut img, &run, FILTERED, false);
    }
    img
}

fn timeline_plot(rows: &[Row]) -> RgbImage {
    let mut img = RgbImage::filled(W, 140, [250, 250, 250]);
    let n = rows.len().max(1) as f64;
    let (l, r) = (MARGIN + 40.0, W as f64 - MARGIN);
    let col_w = (r - l) / n;
    for (k, row) in rows.iter().enumerate() {
        let color = match (row.present, row.detected, row.hit) {
            (_, true, true) => [40, 180, 60],
            (_, true, false) => [220, 40, 40],
            (true, false, _) => [250, 150, 20],
            (false, false, _) => [190, 190, 190],
        };
        let x0 = l + k as f64 * col_w;
        for dx in 0..(col_w.ceil() as usize).max(1) {
            let x = x0 + dx as f64;
            draw_line(&mut img, (x, 40.0), (x, 80.0), color);
            if row.filt_valid {
                draw_line(&mut img, (x, 90.0), (x, 105.0), FILTERED);
            }
        }
    }
    draw_text(
        &mut img,
        (10, 10),
        "detections per frame: green tp, red fp, orange missed, gray empty",
        1,
        [255, 255, 255],
    );
    draw_text(&mut img, (10, 56), "detect", 1, [255, 255, 255]);
    draw_text(&mut img, (10, 94), "filter", 1, [255, 255, 255]);
    let last = rows.last().map_or(0, |r| r.frame);
    draw_text(
        &mut img,
        (l as i64, 115),
        &format!("frame {}", rows.first().map_or(0, |r| r.frame)),
        1,
        [255, 255, 255],
    );
    draw_text(
        &mut img,
        (r as i64 - 60, 115),
        &format!("frame {last}"),
        1,
        [255, 255, 255],
    );
    img
}

/// Writes the three plots of one prediction file into `dir` (which must exist).
pub fn write_plots(dir: &Path, gt: &[GtRecord], pred: &[DetectRecord]) -> Result<(), ImageIoError> {
    let rows = rows(gt, pred);
    save_rgb(&dir.join("errors.png"), &errors_plot(&rows))?;
    save_rgb(&dir.join("trajectory.png"), &trajectory_plot(&rows))?;
    save_rgb(&dir.join("timeline.png"), &timeline_plot(&rows))?;
    Ok(())
}
