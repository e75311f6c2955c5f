//! Scores `detect` output against ground truth with the papers' metrics.
//!
//! Detection (paper 003's rule): a detection is a true positive when its centre is within
//! `marker_diag_px` / [`TP_RADIUS_DIVISOR`] of the true centre; a detection on a frame without a
//! marker, or farther than that, is a false positive; a frame with a marker and no true positive
//! is a false negative. A frame whose truth has part of the marker in view but too little to
//! count as "with the marker" (under [`MIN_VISIBLE_FRACTION`]: a nested marker's replica may
//! still be seen whole) scores neither way: a detection there within the radius is counted as
//! `partial`, one farther away is a false positive. Accuracy over true positives: centre
//! location error (CLE, pixels) and direction error (PDE, degrees) as in paper 001; position
//! error in metres and as a percentage of the true range; rotation error, the angle of
//! R_pred·R_gtᵀ in degrees; the same for the filtered pose on frames where it is valid and the
//! marker is present; and `elapsed_ms`.

pub mod plots;
pub mod report;

use std::collections::HashMap;

use nalgebra::Vector3;
use serde::Serialize;

use crate::geometry::MarkerToCamera;
use crate::io::jsonl::{DetectRecord, GtRecord, Vec3};
use crate::sim::MIN_VISIBLE_FRACTION;

/// The true-positive radius is the marker diagonal divided by this.
pub const TP_RADIUS_DIVISOR: f64 = 8.0;

/// Summary statistics of a set of values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stats {
    /// Count.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// 90th percentile (nearest rank).
    pub p90: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
    /// Maximum.
    pub max: f64,
}

impl Stats {
    /// Statistics of `values` (sorted in place); `None` when empty.
    pub fn of(values: &mut [f64]) -> Option<Stats> {
        if values.is_empty() {
            return None;
        }
        values.sort_by(f64::total_cmp);
        let n = values.len();
        let rank = |q: f64| values[((q * n as f64).ceil() as usize).clamp(1, n) - 1];
        let median = if n % 2 == 1 {
            values[n / 2]
        } else {
            0.5 * (values[n / 2 - 1] + values[n / 2])
        };
        Some(Stats {
            n,
            mean: values.iter().sum::<f64>() / n as f64,
            median,
            p90: rank(0.9),
            p95: rank(0.95),
            max: values[n - 1],
        })
    }
}

/// Errors in evaluation input.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum EvalError {
    /// A prediction refers to a frame the ground truth does not have.
    #[error("prediction for frame {frame} has no ground truth")]
    UnknownFrame {
        /// The frame.
        frame: usize,
    },
    /// The same frame appears twice.
    #[error("frame {frame} appears twice in {what}")]
    Duplicate {
        /// The frame.
        frame: usize,
        /// Which input.
        what: &'static str,
    },
}

/// The scores of one prediction file.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalReport {
    /// Label (usually the file name).
    pub name: String,
    /// Frames in the ground truth.
    pub frames: usize,
    /// Frames with the marker present.
    pub positives: usize,
    /// True positives.
    pub tp: usize,
    /// False positives.
    pub fp: usize,
    /// False negatives.
    pub fn_: usize,
    /// Detections at the marker on frames with part of it in view, too little to count as
    /// with the marker (neither true nor false positives).
    pub partial: usize,
    /// TP / (TP + FP); 1 when nothing was detected.
    pub precision: f64,
    /// TP / (TP + FN); 1 when nothing was there.
    pub recall: f64,
    /// Harmonic mean of precision and recall.
    pub f1: f64,
    /// Centre location error, pixels.
    pub cle_px: Option<Stats>,
    /// Direction error, degrees.
    pub pde_deg: Option<Stats>,
    /// Position error, metres.
    pub position_err_m: Option<Stats>,
    /// Position error, percent of the true range.
    pub position_err_pct: Option<Stats>,
    /// Rotation error, degrees.
    pub rotation_err_deg: Option<Stats>,
    /// Frames with a valid filtered pose while the marker is present.
    pub filtered_valid: usize,
    /// Filtered position error, metres.
    pub filtered_position_err_m: Option<Stats>,
    /// Filtered rotation error, degrees.
    pub filtered_rotation_err_deg: Option<Stats>,
    /// Per-frame jitter of the raw position: RMS of the change of the position error vector
    /// between consecutive frames that both have one, metres.
    pub position_jitter_m: Option<f64>,
    /// The same for the filtered position, over the same pairs of frames (both detected): the
    /// two numbers compare the filter with its input. Its coasting through misses is measured
    /// by the filtered position error instead.
    pub filtered_position_jitter_m: Option<f64>,
    /// Lag of the raw position behind the truth, frames: the shift L minimising the RMS of
    /// t̂(k) − t(k − L), truth interpolated between frames.
    pub lag_frames: Option<f64>,
    /// The same for the filtered position, on the frames that have a raw one.
    pub filtered_lag_frames: Option<f64>,
    /// Processing time per frame, milliseconds.
    pub elapsed_ms: Option<Stats>,
}

fn pose_of(rvec: &Vec3, tvec: &Vec3) -> Option<MarkerToCamera> {
    let (r, t) = ((*rvec)?, (*tvec)?);
    Some(MarkerToCamera::from_rvec_tvec(
        &Vector3::new(r[0], r[1], r[2]),
        &Vector3::new(t[0], t[1], t[2]),
    ))
}

/// Distance between the detected and the true centre, pixels, when both exist.
fn center_error(g: &GtRecord, p: &DetectRecord) -> Option<f64> {
    let (pc, gc) = (p.center_px?, g.center_px?);
    Some(((pc[0] - gc[0]).powi(2) + (pc[1] - gc[1]).powi(2)).sqrt())
}

fn angle_diff_deg(a: f64, b: f64) -> f64 {
    ((a - b + 540.0).rem_euclid(360.0) - 180.0).abs()
}

/// Scores `pred` against `gt`.
pub fn evaluate(
    name: &str,
    gt: &[GtRecord],
    pred: &[DetectRecord],
) -> Result<EvalReport, EvalError> {
    evaluate_with_symmetry(name, gt, pred, 1)
}

/// [`evaluate`] for a marker with an n-fold rotational symmetry (the helipad's "H": 2):
/// rotation and direction errors are taken up to turns of 360°/n.
pub fn evaluate_with_symmetry(
    name: &str,
    gt: &[GtRecord],
    pred: &[DetectRecord],
    symmetry: usize,
) -> Result<EvalReport, EvalError> {
    let n = symmetry.max(1);
    let period = 360.0 / n as f64;
    let dir_err = |a: f64, b: f64| {
        let d = (a - b).rem_euclid(period);
        d.min(period - d)
    };
    let mut by_frame: HashMap<usize, &GtRecord> = HashMap::with_capacity(gt.len());
    for g in gt {
        if by_frame.insert(g.frame, g).is_some() {
            return Err(EvalError::Duplicate {
                frame: g.frame,
                what: "the ground truth",
            });
        }
    }
    let mut seen = HashMap::with_capacity(pred.len());
    let (mut tp, mut fp, mut partial) = (0, 0, 0);
    let mut tp_frames = 0;
    let (mut cle, mut pde, mut pos_m, mut pos_pct, mut rot) =
        (vec![], vec![], vec![], vec![], vec![]);
    let (mut fpos, mut frot, mut elapsed) = (vec![], vec![], vec![]);
    let mut filtered_valid = 0;
    // Per frame index: truth, raw and filtered translations.
    let mut truth_t: HashMap<usize, Vector3<f64>> = HashMap::new();
    let mut raw_t: Vec<(usize, Vector3<f64>)> = Vec::new();
    let mut filt_t: Vec<(usize, Vector3<f64>)> = Vec::new();
    for g in gt {
        if let Some(t) = pose_of(&g.rvec, &g.tvec) {
            truth_t.insert(g.frame, t.translation);
        }
    }
    for p in pred {
        let g = by_frame
            .get(&p.frame)
            .ok_or(EvalError::UnknownFrame { frame: p.frame })?;
        if seen.insert(p.frame, ()).is_some() {
            return Err(EvalError::Duplicate {
                frame: p.frame,
                what: "the predictions",
            });
        }
        if p.error.is_none() && p.elapsed_ms.is_finite() {
            elapsed.push(p.elapsed_ms);
        }
        let truth_pose = pose_of(&g.rvec, &g.tvec);
        if let (Some(f), true, Some(tp_pose)) = (&p.filtered, g.detected, truth_pose) {
            if f.valid {
                if let Some(fp_pose) = pose_of(&f.rvec, &f.tvec) {
                    filtered_valid += 1;
                    filt_t.push((p.frame, fp_pose.translation));
                    fpos.push((fp_pose.translation - tp_pose.translation).norm());
                    frot.push(fp_pose.symmetric_rotation_error(&tp_pose, n).to_degrees());
                }
            }
        }
        if !p.detected {
            continue;
        }
        let within = center_error(g, p).filter(|&d| d <= g.marker_diag_px / TP_RADIUS_DIVISOR);
        let d = match within {
            Some(d) if g.detected => d,
            Some(_) if g.visible_fraction > 0.0 => {
                partial += 1;
                continue;
            }
            _ => {
                fp += 1;
                continue;
            }
        };
        tp += 1;
        tp_frames += 1;
        cle.push(d);
        if let (Some(a), Some(b)) = (p.direction_deg, g.direction_deg) {
            pde.push(if n == 1 {
                angle_diff_deg(a, b)
            } else {
                dir_err(a, b)
            });
        }
        if let (Some(pp), Some(tpose)) = (pose_of(&p.rvec, &p.tvec), truth_pose) {
            let e = (pp.translation - tpose.translation).norm();
            raw_t.push((p.frame, pp.translation));
            pos_m.push(e);
            pos_pct.push(100.0 * e / tpose.range_m().max(1e-9));
            rot.push(pp.symmetric_rotation_error(&tpose, n).to_degrees());
        }
    }
    let positives = gt.iter().filter(|g| g.detected).count();
    let fn_ = positives - tp_frames;
    let precision = if tp + fp > 0 {
        tp as f64 / (tp + fp) as f64
    } else {
        1.0
    };
    let recall = if positives > 0 {
        tp as f64 / positives as f64
    } else {
        1.0
    };
    let f1 = if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    let filt_detected = filtered_where_detected(&filt_t, &raw_t);
    Ok(EvalReport {
        name: name.to_owned(),
        frames: gt.len(),
        positives,
        tp,
        fp,
        fn_,
        partial,
        precision,
        recall,
        f1,
        cle_px: Stats::of(&mut cle),
        pde_deg: Stats::of(&mut pde),
        position_err_m: Stats::of(&mut pos_m),
        position_err_pct: Stats::of(&mut pos_pct),
        rotation_err_deg: Stats::of(&mut rot),
        filtered_valid,
        filtered_position_err_m: Stats::of(&mut fpos),
        filtered_rotation_err_deg: Stats::of(&mut frot),
        position_jitter_m: jitter(&raw_t, &truth_t),
        filtered_position_jitter_m: jitter(&filt_detected, &truth_t),
        lag_frames: lag(&raw_t, &truth_t),
        filtered_lag_frames: lag(&filt_detected, &truth_t),
        elapsed_ms: Stats::of(&mut elapsed),
    })
}

/// The filtered estimates of the frames that also have a raw one.
fn filtered_where_detected(
    filtered: &[(usize, Vector3<f64>)],
    raw: &[(usize, Vector3<f64>)],
) -> Vec<(usize, Vector3<f64>)> {
    let detected: std::collections::HashSet<usize> = raw.iter().map(|(f, _)| *f).collect();
    filtered
        .iter()
        .filter(|(f, _)| detected.contains(f))
        .copied()
        .collect()
}

/// RMS of (e_k − e_{k−1}) over consecutive frames with an estimate, e = estimate − truth.
fn jitter(est: &[(usize, Vector3<f64>)], truth: &HashMap<usize, Vector3<f64>>) -> Option<f64> {
    let mut sorted = est.to_vec();
    sorted.sort_by_key(|(f, _)| *f);
    let (mut sum, mut n) = (0.0, 0usize);
    for w in sorted.windows(2) {
        let ((f0, a), (f1, b)) = (w[0], w[1]);
        if f1 != f0 + 1 {
            continue;
        }
        if let (Some(ta), Some(tb)) = (truth.get(&f0), truth.get(&f1)) {
            sum += ((b - tb) - (a - ta)).norm_squared();
            n += 1;
        }
    }
    (n > 0).then(|| (sum / n as f64).sqrt())
}

/// The shift in frames (−2 … 4, step 0.05) that best aligns the estimate with the truth.
fn lag(est: &[(usize, Vector3<f64>)], truth: &HashMap<usize, Vector3<f64>>) -> Option<f64> {
    let at = |x: f64| -> Option<Vector3<f64>> {
        if x < 0.0 {
            return None;
        }
        let (i, frac) = (x.floor() as usize, x - x.floor());
        let a = truth.get(&i)?;
        if frac == 0.0 {
            return Some(*a);
        }
        let b = truth.get(&(i + 1))?;
        Some(a + (b - a) * frac)
    };
    let mut best: Option<(f64, f64)> = None;
    for step in -40..=80 {
        let l = step as f64 * 0.05;
        let (mut sum, mut n) = (0.0, 0usize);
        for (f, t) in est {
            if let Some(tt) = at(*f as f64 - l) {
                sum += (t - tt).norm_squared();
                n += 1;
            }
        }
        if n * 2 >= est.len() && n > 0 {
            let rms = sum / n as f64;
            if best.is_none_or(|(b, _)| rms < b) {
                best = Some((rms, l));
            }
        }
    }
    best.map(|(_, l)| l)
}

fn stat_cell(s: &Option<Stats>, digits: usize) -> String {
    match s {
        Some(s) => format!(
            "{:.d$} / {:.d$} / {:.d$}",
            s.mean,
            s.median,
            s.p95,
            d = digits
        ),
        None => "–".into(),
    }
}

/// The summary's rows: each a metric's label and its cell per report ("–" where a report has
/// no value), as [`markdown_table`] and the HTML report show them.
pub fn table_rows(reports: &[EvalReport]) -> Vec<(String, Vec<String>)> {
    let mut rows: Vec<(String, Vec<String>)> = Vec::new();
    let mut row = |label: &str, f: &dyn Fn(&EvalReport) -> String| {
        rows.push((label.to_owned(), reports.iter().map(f).collect()));
    };
    row("frames (with marker)", &|r| {
        format!("{} ({})", r.frames, r.positives)
    });
    row("TP / FP / FN", &|r| {
        format!("{} / {} / {}", r.tp, r.fp, r.fn_)
    });
    if reports.iter().any(|r| r.partial > 0) {
        let label = format!(
            "found with under {:.0}% in view",
            MIN_VISIBLE_FRACTION * 100.0
        );
        row(&label, &|r| r.partial.to_string());
    }
    row("precision / recall / F1", &|r| {
        format!("{:.3} / {:.3} / {:.3}", r.precision, r.recall, r.f1)
    });
    row("CLE px (mean / median / p95)", &|r| stat_cell(&r.cle_px, 3));
    row("PDE deg (mean / median / p95)", &|r| {
        stat_cell(&r.pde_deg, 3)
    });
    row("position error % of range", &|r| {
        stat_cell(&r.position_err_pct, 2)
    });
    row("position error m", &|r| stat_cell(&r.position_err_m, 3));
    row("rotation error deg", &|r| stat_cell(&r.rotation_err_deg, 2));
    row("filtered: valid frames", &|r| r.filtered_valid.to_string());
    row("filtered position error m", &|r| {
        stat_cell(&r.filtered_position_err_m, 3)
    });
    row("position jitter mm (raw / filtered)", &|r| {
        let mm = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{:.2}", 1000.0 * v));
        format!(
            "{} / {}",
            mm(r.position_jitter_m),
            mm(r.filtered_position_jitter_m)
        )
    });
    row("lag frames (raw / filtered)", &|r| {
        let f = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.2}"));
        format!("{} / {}", f(r.lag_frames), f(r.filtered_lag_frames))
    });
    row("filtered rotation error deg", &|r| {
        stat_cell(&r.filtered_rotation_err_deg, 2)
    });
    row("elapsed ms (mean / median / p95)", &|r| {
        stat_cell(&r.elapsed_ms, 2)
    });
    row("elapsed ms (p90 / max)", &|r| match &r.elapsed_ms {
        Some(s) => format!("{:.2} / {:.2}", s.p90, s.max),
        None => "–".into(),
    });
    rows
}

/// A markdown table with one column per report.
pub fn markdown_table(reports: &[EvalReport]) -> String {
    let rows = table_rows(reports);
    let mut out = String::from("| metric |");
    for r in reports {
        out.push_str(&format!(" {} |", r.name));
    }
    out.push_str("\n|---|");
    for _ in reports {
        out.push_str("---|");
    }
    out.push('\n');
    for (label, cells) in rows {
        out.push_str(&format!("| {label} |"));
        for c in cells {
            out.push_str(&format!(" {c} |"));
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::jsonl::FilteredRecord;

    fn gt(frame: usize, detected: bool, c: [f64; 2]) -> GtRecord {
        GtRecord {
            frame,
            source: format!("{frame}.png"),
            time_s: frame as f64 * 0.1,
            detected,
            center_px: Some(c),
            direction_deg: Some(10.0),
            rvec: Some([0.0, 3.0, 0.0]),
            tvec: Some([0.0, 0.0, 5.0]),
            marker_diag_px: 80.0,
            visible_fraction: if detected { 1.0 } else { 0.0 },
        }
    }

    fn pred(frame: usize, c: Option<[f64; 2]>) -> DetectRecord {
        DetectRecord {
            frame,
            source: format!("{frame}.png"),
            detected: c.is_some(),
            center_px: c,
            direction_deg: c.map(|_| 355.0),
            rvec: c.map(|_| [0.0, 3.0, 0.0]),
            tvec: c.map(|_| [0.0, 0.1, 5.0]),
            reproj_err_px: None,
            elapsed_ms: 2.0,
            keypoints_px: None,
            filtered: Some(FilteredRecord {
                valid: true,
                confirmed: true,
                tvec: Some([0.0, 0.0, 5.2]),
                rvec: Some([0.0, 3.0, 0.0]),
                velocity_mps: None,
            }),
            notes: Default::default(),
            error: None,
        }
    }

    #[test]
    fn symmetric_errors_ignore_the_markers_own_turns() {
        let a = MarkerToCamera::from_rvec_tvec(
            &Vector3::new(3.0, 0.1, 0.0),
            &Vector3::new(0.0, 0.0, 5.0),
        );
        let half = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
        let b = MarkerToCamera {
            rotation: a.rotation * half,
            ..a
        };
        assert!((a.rotation_error(&b) - std::f64::consts::PI).abs() < 1e-9);
        assert!(a.symmetric_rotation_error(&b, 2) < 1e-9);
        assert!((a.symmetric_rotation_error(&b, 1) - std::f64::consts::PI).abs() < 1e-9);
        let gt = vec![gt(0, true, [100.0, 100.0])];
        let mut p = pred(0, Some([100.0, 100.0]));
        p.direction_deg = Some(10.0 + 180.0 + 0.5);
        let r = evaluate_with_symmetry("x", &gt, &[p.clone()], 2).unwrap();
        assert!((r.pde_deg.unwrap().mean - 0.5).abs() < 1e-9);
        let r = evaluate("x", &gt, &[p]).unwrap();
        assert!((r.pde_deg.unwrap().mean - 179.5).abs() < 1e-9);
    }

    #[test]
    fn a_marker_too_little_in_view_scores_neither_way() {
        // 40% of the marker in view: a detection where it is counts as neither true nor false,
        // one elsewhere is false, a miss is no false negative.
        let mut g = vec![gt(0, false, [100.0, 100.0]), gt(1, false, [100.0, 100.0])];
        for r in &mut g {
            r.visible_fraction = 0.4;
        }
        g.push(gt(2, false, [100.0, 100.0]));
        let p = vec![
            pred(0, Some([103.0, 100.0])),
            pred(1, Some([150.0, 100.0])),
            pred(2, None),
        ];
        let r = evaluate("p", &g, &p).unwrap();
        assert_eq!((r.tp, r.fp, r.fn_, r.partial), (0, 1, 0, 1));
        assert!(markdown_table(&[r]).contains("| found with under 60% in view | 1 |"));
    }

    #[test]
    fn counts_follow_the_diagonal_rule() {
        let g = vec![
            gt(0, true, [100.0, 100.0]),
            gt(1, true, [100.0, 100.0]),
            gt(2, false, [0.0, 0.0]),
            gt(3, true, [50.0, 50.0]),
        ];
        // Frame 0 within 80/8 = 10 px; frame 1 off by 11 px; frame 2 has no marker; frame 3 missed.
        let p = vec![
            pred(0, Some([106.0, 108.0])),
            pred(1, Some([111.0, 100.0])),
            pred(2, Some([5.0, 5.0])),
            pred(3, None),
        ];
        let r = evaluate("p", &g, &p).unwrap();
        assert_eq!((r.tp, r.fp, r.fn_), (1, 2, 2));
        assert!((r.precision - 1.0 / 3.0).abs() < 1e-12 && (r.recall - 1.0 / 3.0).abs() < 1e-12);
        let cle = r.cle_px.unwrap();
        assert!((cle.mean - 10.0).abs() < 1e-12);
        // Direction wraps around 0: 355° vs 10° is 15°.
        assert!((r.pde_deg.unwrap().mean - 15.0).abs() < 1e-12);
        assert!((r.position_err_pct.unwrap().mean - 2.0).abs() < 1e-9);
        assert!(r.rotation_err_deg.unwrap().max < 1e-9);
        assert_eq!(r.filtered_valid, 3);
        assert!((r.filtered_position_err_m.unwrap().median - 0.2).abs() < 1e-9);
        assert!(markdown_table(&[r]).contains("| TP / FP / FN | 1 / 2 / 2 |"));
    }

    #[test]
    fn unknown_and_duplicate_frames_are_errors() {
        let g = vec![gt(0, true, [1.0, 1.0])];
        assert_eq!(
            evaluate("p", &g, &[pred(5, None)]),
            Err(EvalError::UnknownFrame { frame: 5 })
        );
        assert!(evaluate("p", &g, &[pred(0, None), pred(0, None)]).is_err());
    }

    #[test]
    fn stats_use_nearest_rank() {
        let mut v: Vec<f64> = (1..=20).map(|x| x as f64).collect();
        let s = Stats::of(&mut v).unwrap();
        assert_eq!((s.median, s.p90, s.p95, s.max), (10.5, 18.0, 19.0, 20.0));
        assert!(Stats::of(&mut []).is_none());
    }

    #[test]
    fn jitter_and_lag_of_a_delayed_noisy_track() {
        // The truth moves 0.1 m per frame along x; the raw estimate is exact but alternates
        // ±1 cm in y; the filtered one is smooth and one frame late.
        let n = 40;
        let truth: Vec<GtRecord> = (0..n)
            .map(|i| GtRecord {
                tvec: Some([0.1 * i as f64, 0.0, 5.0]),
                ..gt(i, true, [100.0, 100.0])
            })
            .collect();
        // Frame 20 is missed, and the filter's prediction there is 1 m off: jitter compares
        // the filter with its input on the frames both have, so it does not count.
        let preds: Vec<DetectRecord> = (0..n)
            .map(|i| {
                let mut p = pred(i, (i != 20).then_some([100.0, 100.0]));
                let wobble = if i % 2 == 0 { 0.01 } else { -0.01 };
                let coast = if i == 20 { 1.0 } else { 0.0 };
                p.tvec = (i != 20).then_some([0.1 * i as f64, wobble, 5.0]);
                p.filtered = Some(FilteredRecord {
                    valid: true,
                    confirmed: true,
                    tvec: Some([0.1 * (i as f64 - 1.0) + coast, 0.0, 5.0]),
                    rvec: Some([0.0, 3.0, 0.0]),
                    velocity_mps: None,
                });
                p
            })
            .collect();
        let r = evaluate("t", &truth, &preds).expect("report");
        assert!((r.position_jitter_m.expect("raw") - 0.02).abs() < 1e-9);
        assert!(r.filtered_position_jitter_m.expect("filtered") < 1e-9);
        assert!(r.lag_frames.expect("raw lag").abs() < 1e-9);
        assert!((r.filtered_lag_frames.expect("lag") - 1.0).abs() < 1e-9);
    }
}
