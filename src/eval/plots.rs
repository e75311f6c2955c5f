//! Charts of a run against its ground truth (`touchdown eval --plots DIR`, and inside
//! `--report`), drawn with `plotters`: PNG through its bitmap backend, SVG through its SVG
//! backend, text in the DejaVu Sans cut shipped in `assets/fonts`
//! ([`crate::image::draw::register_font`]: no system font lookup). Each prediction file is a [`Run`]; a chart draws every run given, each in its
//! own colour, named in the legend:
//!
//! - [`Chart::Errors`]: per frame, the centre location error (px) and the position error (% of
//!   range) of the raw detections (dots) and the filtered pose (line), as paper 001's figs.
//!   12–13;
//! - [`Chart::Rotation`]: the rotation error per frame, raw and filtered (degrees);
//! - [`Chart::Timing`]: the detector's time per frame (ms);
//! - [`Chart::Trajectory`]: the camera's position in the marker frame, true (gray) against the
//!   raw and filtered estimates, seen from above (equal scales) and as altitude per frame, as
//!   paper 002's fig. 6;
//! - [`Chart::Timeline`]: per run, one column per frame: true positive (green), false positive
//!   (red), missed (orange), correctly empty (gray), and below it whether the filtered pose was
//!   valid (blue).
//!
//! Axis ticks are "nice" ([`nice_axis`]: steps of 1, 2 or 5 × 10ⁿ, the axis ends on a tick).

use std::collections::HashMap;
use std::path::Path;

use nalgebra::Vector3;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{center_error, pose_of, TP_RADIUS_DIVISOR};
use crate::image::draw::{register_font, FONT};
use crate::image::{save_rgb, ImageIoError, RgbImage};
use crate::io::{DetectRecord, GtRecord};

const TRUTH: RGBColor = RGBColor(120, 120, 120);
/// Per run: the raw detections' colour and the filtered pose's.
const PALETTE: [(RGBColor, RGBColor); 4] = [
    (RGBColor(235, 130, 20), RGBColor(40, 100, 230)),
    (RGBColor(170, 60, 190), RGBColor(20, 150, 140)),
    (RGBColor(210, 40, 60), RGBColor(90, 150, 30)),
    (RGBColor(140, 90, 40), RGBColor(90, 90, 160)),
];
const TP_COLOUR: RGBColor = RGBColor(40, 170, 60);
const FP_COLOUR: RGBColor = RGBColor(220, 40, 40);
const MISS_COLOUR: RGBColor = RGBColor(245, 150, 20);
const EMPTY_COLOUR: RGBColor = RGBColor(200, 200, 200);
const VALID_COLOUR: RGBColor = RGBColor(40, 100, 230);

/// A chart could not be drawn or saved.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The plotting library failed.
    #[error("cannot draw the {chart} chart: {message}")]
    Draw {
        /// Which chart.
        chart: &'static str,
        /// What the library said.
        message: String,
    },
    /// The PNG could not be written.
    #[error(transparent)]
    Save(#[from] ImageIoError),
}

/// One frame's numbers.
#[derive(Clone, Debug)]
struct Row {
    frame: usize,
    present: bool,
    detected: bool,
    hit: bool,
    cle: Option<f64>,
    pos_pct: Option<f64>,
    fpos_pct: Option<f64>,
    rot_deg: Option<f64>,
    frot_deg: Option<f64>,
    elapsed_ms: Option<f64>,
    truth_cam: Option<Vector3<f64>>,
    raw_cam: Option<Vector3<f64>>,
    filt_cam: Option<Vector3<f64>>,
    filt_valid: bool,
}

/// One prediction file against the ground truth, frame by frame, as the charts draw it.
#[derive(Clone, Debug)]
pub struct Run {
    /// The name in the legends (usually the file's).
    pub name: String,
    rows: Vec<Row>,
}

impl Run {
    /// `pred` scored frame by frame against `gt` (rotation errors taken up to the marker's
    /// `symmetry`: 2 for the helipad's "H"); frames the predictions lack count as not detected.
    pub fn new(name: &str, gt: &[GtRecord], pred: &[DetectRecord], symmetry: usize) -> Self {
        let n = symmetry.max(1);
        let by_frame: HashMap<usize, &DetectRecord> = pred.iter().map(|p| (p.frame, p)).collect();
        let mut rows: Vec<Row> = gt
            .iter()
            .map(|g| {
                let p = by_frame.get(&g.frame).copied();
                let truth = pose_of(&g.rvec, &g.tvec);
                let raw = p
                    .filter(|p| p.detected)
                    .and_then(|p| pose_of(&p.rvec, &p.tvec));
                let filt = p
                    .and_then(|p| p.filtered.as_ref())
                    .filter(|f| f.valid)
                    .and_then(|f| pose_of(&f.rvec, &f.tvec));
                let cle = p.filter(|p| p.detected).and_then(|p| center_error(g, p));
                let hit =
                    cle.is_some_and(|d| g.detected && d <= g.marker_diag_px / TP_RADIUS_DIVISOR);
                let pct = |est: Option<crate::geometry::MarkerToCamera>| {
                    est.zip(truth).map(|(e, t)| {
                        100.0 * (e.translation - t.translation).norm() / t.range_m().max(1e-9)
                    })
                };
                let rot = |est: Option<crate::geometry::MarkerToCamera>| {
                    est.zip(truth)
                        .map(|(e, t)| e.symmetric_rotation_error(&t, n).to_degrees())
                };
                Row {
                    frame: g.frame,
                    present: g.detected,
                    detected: p.is_some_and(|p| p.detected),
                    hit,
                    cle: cle.filter(|_| hit),
                    pos_pct: pct(raw).filter(|_| hit),
                    fpos_pct: pct(filt).filter(|_| g.detected),
                    rot_deg: rot(raw).filter(|_| hit),
                    frot_deg: rot(filt).filter(|_| g.detected),
                    elapsed_ms: p
                        .filter(|p| p.error.is_none())
                        .map(|p| p.elapsed_ms)
                        .filter(|t| t.is_finite()),
                    truth_cam: truth.map(|t| t.camera_position_m()),
                    raw_cam: raw.filter(|_| hit).map(|r| r.camera_position_m()),
                    filt_cam: filt.map(|f| f.camera_position_m()),
                    filt_valid: filt.is_some(),
                }
            })
            .collect();
        rows.sort_by_key(|r| r.frame);
        Self {
            name: name.to_owned(),
            rows,
        }
    }

    fn has_filtered(&self) -> bool {
        self.rows.iter().any(|r| r.filt_valid)
    }

    fn has_times(&self) -> bool {
        self.rows.iter().any(|r| r.elapsed_ms.is_some())
    }
}

/// The charts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Chart {
    /// Centre location and position errors per frame.
    Errors,
    /// Rotation error per frame.
    Rotation,
    /// The detector's time per frame.
    Timing,
    /// The camera's path: top view and altitude.
    Trajectory,
    /// What each frame was: found, false, missed, empty; the filter's validity.
    Timeline,
}

impl Chart {
    /// Every chart, in the report's order.
    pub const ALL: [Chart; 5] = [
        Chart::Timeline,
        Chart::Errors,
        Chart::Rotation,
        Chart::Trajectory,
        Chart::Timing,
    ];

    /// The file stem of its PNG (`errors` → `errors.png`).
    pub fn stem(self) -> &'static str {
        match self {
            Chart::Errors => "errors",
            Chart::Rotation => "rotation",
            Chart::Timing => "timing",
            Chart::Trajectory => "trajectory",
            Chart::Timeline => "timeline",
        }
    }

    /// What it shows, a sentence for the report's caption.
    pub fn description(self) -> &'static str {
        match self {
            Chart::Errors => "Per frame found: the distance of the detected centre from the true one, and the position's error as a share of the camera's distance to the marker (dots: each frame's detection; lines: the filtered pose).",
            Chart::Rotation => "Per frame found: the angle between the estimated and the true orientation of the marker (up to the marker's own symmetry).",
            Chart::Timing => "The detector's time on each frame, decoding excluded.",
            Chart::Trajectory => "The camera's position in the marker's frame (x, y on the ground; altitude above it), true and estimated; the top view has equal scales.",
            Chart::Timeline => "One column a frame: whether the marker was found, falsely found elsewhere, missed, or rightly not found; below it, whether the tracker's filtered pose was valid.",
        }
    }

    fn size(self, runs: usize) -> (u32, u32) {
        match self {
            Chart::Errors => (1000, 380),
            Chart::Rotation | Chart::Timing => (1000, 320),
            Chart::Trajectory => (1000, 440),
            Chart::Timeline => (1000, 130 + 56 * runs.max(1) as u32),
        }
    }
}

/// An axis: its ends, its tick step and its ticks (see [`nice_axis`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// Lower end (a multiple of `step`).
    pub lo: f64,
    /// Upper end (a multiple of `step`).
    pub hi: f64,
    /// Distance between ticks: 1, 2 or 5 × 10ⁿ.
    pub step: f64,
    /// The ticks from `lo` to `hi`.
    pub ticks: Vec<f64>,
}

impl Axis {
    /// A tick's label, with the decimals the step needs.
    pub fn label(&self, v: f64) -> String {
        let decimals = (-self.step.log10().floor()).max(0.0) as usize;
        let text = format!("{v:.decimals$}");
        // No "-0" or "-0.0".
        if text
            .trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            text.trim_start_matches('-').to_owned()
        } else {
            text
        }
    }
}

/// The axis over `[lo, hi]` with at most `max_ticks` ticks (at least 3: a range across zero
/// needs them): the smallest step of 1, 2 or 5 × 10ⁿ that needs no more, the ends widened to
/// the ticks round them. An empty or non-finite range gives the axis round 0 to 1; a single
/// value, the unit around it.
pub fn nice_axis(lo: f64, hi: f64, max_ticks: usize) -> Axis {
    let max_ticks = max_ticks.max(3);
    let (mut lo, mut hi) = if lo.is_finite() && hi.is_finite() {
        (lo.min(hi), lo.max(hi))
    } else {
        (0.0, 1.0)
    };
    if hi - lo < 1e-12 * hi.abs().max(lo.abs()).max(1e-300) {
        lo -= 0.5 * lo.abs().max(1.0);
        hi += 0.5 * hi.abs().max(1.0);
    }
    let raw = (hi - lo) / (max_ticks - 1) as f64;
    let mut magnitude = 10f64.powf(raw.log10().floor());
    // A step of (hi − lo) or more always fits 3 ticks; a few decades at most are tried.
    let mut found = None;
    for _ in 0..8 {
        found = [1.0, 2.0, 5.0].iter().find_map(|m| {
            let step = m * magnitude;
            let (k0, k1) = ((lo / step).floor(), (hi / step).ceil());
            (((k1 - k0) as usize) < max_ticks).then_some((k0, k1, step))
        });
        if found.is_some() {
            break;
        }
        magnitude *= 10.0;
    }
    // (Never reached: the two ends as the ticks.)
    let (k0, k1, step) = found.unwrap_or((lo / (hi - lo), lo / (hi - lo) + 1.0, hi - lo));
    let ticks: Vec<f64> = (0..=((k1 - k0) as i64))
        .map(|i| (k0 + i as f64) * step)
        .collect();
    Axis {
        lo: k0 * step,
        hi: k1 * step,
        step,
        ticks,
    }
}

fn axis_of(values: impl Iterator<Item = f64>, from_zero: bool, max_ticks: usize) -> Axis {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    match (lo <= hi, from_zero) {
        (false, _) => nice_axis(0.0, 1.0, max_ticks),
        (true, true) => nice_axis(0.0, hi.max(1e-6), max_ticks),
        (true, false) => nice_axis(lo, hi, max_ticks),
    }
}

type Coord = Cartesian2d<RangedCoordf64, RangedCoordf64>;
type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A chart panel with nice axes, titled, its axes named with their units. The axes end on
/// [`nice_axis`]'s ticks and ask plotters for as many labels: its own choice is then the same
/// 1, 2 or 5 × 10ⁿ step.
fn panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    x: &Axis,
    y: &Axis,
    x_desc: &str,
    y_desc: &str,
) -> Result<ChartContext<'a, DB, Coord>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 17))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(60)
        .build_cartesian_2d(x.lo..x.hi, y.lo..y.hi)?;
    let (xl, yl) = (x.clone(), y.clone());
    chart
        .configure_mesh()
        .x_labels(x.ticks.len())
        .y_labels(y.ticks.len())
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .x_label_formatter(&move |v| xl.label(*v))
        .y_label_formatter(&move |v| yl.label(*v))
        .draw()?;
    Ok(chart)
}

/// Runs of consecutive frames with a point, so lines do not bridge gaps.
fn point_runs(rows: &[Row], f: impl Fn(&Row) -> Option<(f64, f64)>) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut last: Option<usize> = None;
    for r in rows {
        if let Some(p) = f(r) {
            if out.is_empty() || last.is_none_or(|l| r.frame != l + 1) {
                out.push(Vec::new());
            }
            if let Some(seg) = out.last_mut() {
                seg.push(p);
            }
            last = Some(r.frame);
        }
    }
    out
}

/// [`point_runs`] of a finite value per frame, against the frame.
fn segments(rows: &[Row], f: impl Fn(&Row) -> Option<f64>) -> Vec<Vec<(f64, f64)>> {
    point_runs(rows, |r| {
        f(r).filter(|v| v.is_finite()).map(|v| (r.frame as f64, v))
    })
}

/// A series drawn as dots (raw detections) or a line (filtered, truth), named once in the
/// legend; values are clamped into the axes so none is lost off the chart.
fn series<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Coord>,
    segs: Vec<Vec<(f64, f64)>>,
    colour: RGBColor,
    dots: bool,
    label: &str,
) -> DrawResult<DB> {
    let (xr, yr) = (chart.x_range(), chart.y_range());
    let clamp = |(x, y): (f64, f64)| (x.clamp(xr.start, xr.end), y.clamp(yr.start, yr.end));
    let mut labelled = false;
    for seg in segs {
        let pts: Vec<(f64, f64)> = seg.into_iter().map(clamp).collect();
        let anno = if dots {
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 2, colour.filled())))?
        } else {
            chart.draw_series(LineSeries::new(pts, colour.stroke_width(2)))?
        };
        if !labelled {
            labelled = true;
            if dots {
                anno.label(label)
                    .legend(move |(x, y)| Circle::new((x + 10, y), 3, colour.filled()));
            } else {
                anno.label(label).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            }
        }
    }
    Ok(())
}

fn legend<'a, DB: DrawingBackend + 'a>(chart: &mut ChartContext<'a, DB, Coord>) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .label_font((FONT, 13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
}

fn colours(k: usize) -> (RGBColor, RGBColor) {
    PALETTE[k % PALETTE.len()]
}

/// "NAME: what", or just "what" for a lone run.
fn named(runs: &[Run], run: &Run, what: &str) -> String {
    if runs.len() == 1 {
        what.to_owned()
    } else {
        format!("{}: {what}", short(&run.name, 28))
    }
}

fn short(name: &str, chars: usize) -> String {
    if name.chars().count() <= chars {
        name.to_owned()
    } else {
        let tail: String = name.chars().rev().take(chars - 1).collect();
        format!("…{}", tail.chars().rev().collect::<String>())
    }
}

fn frame_axis(runs: &[Run]) -> Axis {
    axis_of(
        runs.iter()
            .flat_map(|r| r.rows.iter().map(|row| row.frame as f64)),
        false,
        11,
    )
}

/// A number of a frame's row, where it has one.
type RowValue = dyn Fn(&Row) -> Option<f64>;

/// Per frame, a raw value (dots) and a filtered one (line) of every run.
fn per_frame<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    runs: &[Run],
    title: &str,
    y_desc: &str,
    raw: &RowValue,
    filtered: Option<&RowValue>,
) -> DrawResult<DB> {
    let x = frame_axis(runs);
    let values = runs.iter().flat_map(|r| {
        r.rows
            .iter()
            .flat_map(|row| [raw(row), filtered.and_then(|f| f(row))])
            .flatten()
    });
    let y = axis_of(values, true, 7);
    let mut chart = panel(area, title, &x, &y, "frame", y_desc)?;
    for (k, run) in runs.iter().enumerate() {
        let (c_raw, c_filt) = colours(k);
        series(
            &mut chart,
            segments(&run.rows, raw),
            c_raw,
            true,
            &named(runs, run, "raw"),
        )?;
        if let (Some(f), true) = (filtered, run.has_filtered()) {
            series(
                &mut chart,
                segments(&run.rows, f),
                c_filt,
                false,
                &named(runs, run, "filtered"),
            )?;
        }
    }
    legend(&mut chart)
}

fn errors_chart<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, runs: &[Run]) -> DrawResult<DB> {
    let (left, right) = root.split_horizontally(root.dim_in_pixel().0 / 2);
    per_frame(&left, runs, "Centre location error", "px", &|r| r.cle, None)?;
    per_frame(
        &right,
        runs,
        "Position error",
        "% of range",
        &|r| r.pos_pct,
        Some(&|r| r.fpos_pct),
    )
}

fn rotation_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    runs: &[Run],
) -> DrawResult<DB> {
    per_frame(
        root,
        runs,
        "Rotation error",
        "degrees",
        &|r| r.rot_deg,
        Some(&|r| r.frot_deg),
    )
}

fn timing_chart<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, runs: &[Run]) -> DrawResult<DB> {
    let x = frame_axis(runs);
    let y = axis_of(
        runs.iter()
            .flat_map(|r| r.rows.iter().filter_map(|row| row.elapsed_ms)),
        true,
        7,
    );
    let mut chart = panel(root, "Detector time", &x, &y, "frame", "ms")?;
    for (k, run) in runs.iter().enumerate().filter(|(_, r)| r.has_times()) {
        let (c, _) = colours(k);
        let segs = segments(&run.rows, |r| r.elapsed_ms);
        series(
            &mut chart,
            segs.clone(),
            c,
            false,
            &named(runs, run, "time"),
        )?;
        chart.draw_series(
            segs.iter()
                .flatten()
                .map(|&p| Circle::new(p, 2, c.filled())),
        )?;
    }
    legend(&mut chart)
}

/// Which of a frame's camera positions.
#[derive(Clone, Copy)]
enum Position {
    Truth,
    Raw,
    Filtered,
}

impl Row {
    fn position(&self, which: Position) -> Option<Vector3<f64>> {
        match which {
            Position::Truth => self.truth_cam,
            Position::Raw => self.raw_cam,
            Position::Filtered => self.filt_cam,
        }
    }
}

/// A frame's row and one of its positions as a chart's point.
type Projection = dyn Fn(&Row, Vector3<f64>) -> (f64, f64);

/// The true path (the first run's: they share it) as a gray line, then each run's raw
/// positions as dots and filtered ones as a line, each a point by `project`.
fn positions<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Coord>,
    runs: &[Run],
    project: &Projection,
) -> DrawResult<DB> {
    let segs = |rows: &[Row], which: Position| {
        point_runs(rows, |r| r.position(which).map(|p| project(r, p)))
    };
    if let Some(first) = runs.first() {
        series(
            chart,
            segs(&first.rows, Position::Truth),
            TRUTH,
            false,
            "truth",
        )?;
    }
    for (k, run) in runs.iter().enumerate() {
        let (c_raw, c_filt) = colours(k);
        let raw = segs(&run.rows, Position::Raw);
        series(chart, raw, c_raw, true, &named(runs, run, "raw"))?;
        let filtered = segs(&run.rows, Position::Filtered);
        series(
            chart,
            filtered,
            c_filt,
            false,
            &named(runs, run, "filtered"),
        )?;
    }
    legend(chart)
}

fn trajectory_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    runs: &[Run],
) -> DrawResult<DB> {
    let (w, h) = root.dim_in_pixel();
    let (left, right) = root.split_horizontally(h.min(w / 2));
    let truth: Vec<Vector3<f64>> = runs
        .first()
        .map(|r| r.rows.iter().filter_map(|row| row.truth_cam).collect())
        .unwrap_or_default();
    // The same scale on both axes of the top view: the wider span sets both.
    let (xa, ya) = (
        axis_of(truth.iter().map(|p| p.x), false, 7),
        axis_of(truth.iter().map(|p| p.y), false, 7),
    );
    let span = (xa.hi - xa.lo).max(ya.hi - ya.lo);
    let centred = |a: &Axis| {
        let mid = 0.5 * (a.lo + a.hi);
        nice_axis(mid - 0.5 * span, mid + 0.5 * span, 7)
    };
    let (xa, ya) = (centred(&xa), centred(&ya));
    let mut top = panel(&left, "Seen from above", &xa, &ya, "x (m)", "y (m)")?;
    positions(&mut top, runs, &|_, p| (p.x, p.y))?;
    let x = frame_axis(runs);
    let alt = runs.iter().flat_map(|r| {
        r.rows
            .iter()
            .flat_map(|row| [row.truth_cam, row.raw_cam, row.filt_cam])
            .flatten()
            .map(|p| p.z)
    });
    let y = axis_of(alt, false, 7);
    let mut chart = panel(&right, "Altitude", &x, &y, "frame", "m")?;
    positions(&mut chart, runs, &|r, p| (r.frame as f64, p.z))
}

fn timeline_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    runs: &[Run],
) -> DrawResult<DB> {
    let x = frame_axis(runs);
    // Two bands a run, from the top: its detections, then its filter.
    let mut names: Vec<String> = Vec::new();
    for run in runs {
        names.push(if runs.len() == 1 {
            "detect".to_owned()
        } else {
            short(&run.name, 18)
        });
        names.push("filter".to_owned());
    }
    let bands = names.len().max(1);
    let mut chart = ChartBuilder::on(root)
        .caption("Detections per frame", (FONT, 17))
        .margin(12)
        .margin_bottom(34)
        .x_label_area_size(44)
        .y_label_area_size(140)
        .build_cartesian_2d(x.lo..x.hi, 0.0..bands as f64)?;
    let xl = x.clone();
    // Ticks every half band (plotters' step for 2·bands + 1 labels): the names at the bands'
    // middles, nothing at their edges.
    let band_name = move |v: &f64| {
        let middle = (v - v.floor() - 0.5).abs() < 1e-6;
        let i = bands - 1 - (v.floor().max(0.0) as usize).min(bands - 1);
        if middle {
            names.get(i).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_y_mesh()
        .x_labels(x.ticks.len())
        .y_labels(2 * bands + 1)
        .x_desc("frame")
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .x_label_formatter(&move |v| xl.label(*v))
        .y_label_formatter(&band_name)
        .draw()?;
    for (k, run) in runs.iter().enumerate() {
        let top = (bands - 2 * k) as f64;
        chart.draw_series(run.rows.iter().map(|row| {
            let colour = match (row.present, row.detected, row.hit) {
                (_, true, true) => TP_COLOUR,
                (_, true, false) => FP_COLOUR,
                (true, false, _) => MISS_COLOUR,
                (false, false, _) => EMPTY_COLOUR,
            };
            let f = row.frame as f64;
            Rectangle::new(
                [(f - 0.5, top - 0.9), (f + 0.5, top - 0.1)],
                colour.filled(),
            )
        }))?;
        chart.draw_series(run.rows.iter().filter(|r| r.filt_valid).map(|row| {
            let f = row.frame as f64;
            Rectangle::new(
                [(f - 0.5, top - 1.75), (f + 0.5, top - 1.25)],
                VALID_COLOUR.filled(),
            )
        }))?;
    }
    // The colours' key, one row under the chart.
    let font = TextStyle::from((FONT, 13).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    let (mut x, y) = (150i32, root.dim_in_pixel().1 as i32 - 18);
    for (name, colour) in [
        ("found", TP_COLOUR),
        ("false", FP_COLOUR),
        ("missed", MISS_COLOUR),
        ("no marker, none found", EMPTY_COLOUR),
        ("filtered pose valid", VALID_COLOUR),
    ] {
        root.draw(&Rectangle::new(
            [(x, y - 5), (x + 14, y + 5)],
            colour.filled(),
        ))?;
        root.draw(&Text::new(name, (x + 19, y), font.clone()))?;
        let (w, _) = root.estimate_text_size(name, &font)?;
        x += 19 + w as i32 + 22;
    }
    Ok(())
}

fn draw_chart<DB: DrawingBackend>(
    chart: Chart,
    root: &DrawingArea<DB, Shift>,
    runs: &[Run],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    match chart {
        Chart::Errors => errors_chart(root, runs),
        Chart::Rotation => rotation_chart(root, runs),
        Chart::Timing => timing_chart(root, runs),
        Chart::Trajectory => trajectory_chart(root, runs),
        Chart::Timeline => timeline_chart(root, runs),
    }?;
    root.present()
}

fn draw_error(chart: Chart, e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw {
        chart: chart.stem(),
        message: e.to_string(),
    }
}

/// `chart` of `runs` as an RGB bitmap.
pub fn render_png(chart: Chart, runs: &[Run]) -> Result<RgbImage, PlotError> {
    register_font();
    let (w, h) = chart.size(runs.len());
    let mut buf = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw_chart(chart, &root, runs).map_err(|e| draw_error(chart, e))?;
    }
    let pixels: Vec<[u8; 3]> = buf.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
    RgbImage::from_vec(w as usize, h as usize, pixels).map_err(|e| draw_error(chart, e))
}

/// `chart` of `runs` as an SVG document (text as SVG text, for a page to show inline).
pub fn render_svg(chart: Chart, runs: &[Run]) -> Result<String, PlotError> {
    register_font();
    let (w, h) = chart.size(runs.len());
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (w, h)).into_drawing_area();
        draw_chart(chart, &root, runs).map_err(|e| draw_error(chart, e))?;
    }
    Ok(out)
}

/// Writes every chart of `runs` into `dir` (which must exist) as `STEM.png`.
pub fn write_plots(dir: &Path, runs: &[Run]) -> Result<(), PlotError> {
    for chart in Chart::ALL {
        save_rgb(
            &dir.join(format!("{}.png", chart.stem())),
            &render_png(chart, runs)?,
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_one_two_or_five_times_a_power_of_ten() {
        for (lo, hi) in [
            (-4.0, 93.0),
            (0.39, 1.38),
            (0.0, 1.0),
            (0.0, 0.013),
            (-250.0, 7.0),
            (3.0, 3.0),
            (1e-7, 3e-7),
            (12.0, 12000.0),
            (0.0, 89.0),
        ] {
            for max in [3, 5, 7, 11] {
                let a = nice_axis(lo, hi, max);
                assert!(
                    a.ticks.len() <= max && a.ticks.len() >= 2,
                    "{lo}..{hi}: {a:?}"
                );
                assert!(
                    a.lo <= lo.min(hi) && a.hi >= hi.max(lo),
                    "{lo}..{hi}: {a:?}"
                );
                let mantissa = a.step / 10f64.powf(a.step.log10().floor());
                assert!(
                    [1.0, 2.0, 5.0].iter().any(|m| (mantissa - m).abs() < 1e-9),
                    "{lo}..{hi}: step {}",
                    a.step
                );
                for w in a.ticks.windows(2) {
                    assert!((w[1] - w[0] - a.step).abs() < 1e-9 * a.step);
                }
                for t in &a.ticks {
                    assert!((t / a.step - (t / a.step).round()).abs() < 1e-9);
                }
                // plotters, asked for as many labels on this axis, puts them on these ticks.
                let drawn = RangedCoordf64::from(a.lo..a.hi).key_points(a.ticks.len());
                assert_eq!(
                    drawn.len(),
                    a.ticks.len(),
                    "{lo}..{hi} max {max}: {drawn:?}"
                );
                for (d, t) in drawn.iter().zip(&a.ticks) {
                    assert!(
                        (d - t).abs() <= 1e-9 * a.step,
                        "{lo}..{hi}: {drawn:?} {a:?}"
                    );
                }
                // The next smaller nice step would need more ticks than allowed.
                let finer = if (mantissa - 5.0).abs() < 1e-9 {
                    0.4
                } else {
                    0.5
                } * a.step;
                let needed = ((hi.max(lo) / finer).ceil() - (lo.min(hi) / finer).floor()) as usize;
                assert!(
                    needed + 1 > max || (hi - lo).abs() < 1e-12,
                    "{lo}..{hi} max {max}: step {} is not the smallest",
                    a.step
                );
            }
        }
        // The examples: −4 … 93 and 0.39 … 1.38.
        let a = nice_axis(-4.0, 93.0, 7);
        assert_eq!(a.ticks, vec![-20.0, 0.0, 20.0, 40.0, 60.0, 80.0, 100.0]);
        let labels: Vec<String> = nice_axis(0.39, 1.38, 7)
            .ticks
            .iter()
            .map(|&t| nice_axis(0.39, 1.38, 7).label(t))
            .collect();
        assert_eq!(labels, ["0.2", "0.4", "0.6", "0.8", "1.0", "1.2", "1.4"]);
        assert_eq!(nice_axis(-1.0, 1.0, 3).label(0.0), "0");
    }

    fn truth(frame: usize, detected: bool) -> GtRecord {
        GtRecord {
            frame,
            source: format!("frame_{frame:05}.png"),
            time_s: frame as f64 / 15.0,
            detected,
            center_px: Some([320.0, 240.0]),
            direction_deg: Some(90.0),
            rvec: Some([3.1, 0.0, 0.0]),
            tvec: Some([0.1 * frame as f64, 0.0, 5.0 - 0.05 * frame as f64]),
            marker_diag_px: 100.0,
            visible_fraction: if detected { 1.0 } else { 0.0 },
        }
    }

    fn found(g: &GtRecord, dx: f64) -> DetectRecord {
        DetectRecord {
            frame: g.frame,
            source: g.source.clone(),
            detected: true,
            center_px: g.center_px.map(|c| [c[0] + dx, c[1]]),
            direction_deg: g.direction_deg,
            rvec: g.rvec,
            tvec: g.tvec.map(|t| [t[0] + 0.01, t[1], t[2]]),
            reproj_err_px: Some(0.2),
            elapsed_ms: 1.0 + g.frame as f64 * 0.1,
            keypoints_px: None,
            filtered: None,
            notes: Default::default(),
            error: None,
        }
    }

    #[test]
    fn every_chart_draws_as_png_and_svg_with_text() {
        let gt: Vec<GtRecord> = (0..30).map(|i| truth(i, i != 29)).collect();
        let mut pred: Vec<DetectRecord> = gt.iter().map(|g| found(g, 1.0)).collect();
        pred[5].detected = false;
        pred[29].center_px = Some([10.0, 10.0]);
        let runs = vec![
            Run::new("a.jsonl", &gt, &pred, 1),
            Run::new("b.jsonl", &gt, &pred[..20], 1),
        ];
        for chart in Chart::ALL {
            let png = render_png(chart, &runs).expect("png");
            // Something but white was drawn.
            let inked = png
                .as_slice()
                .iter()
                .filter(|p| **p != [255, 255, 255])
                .count();
            assert!(inked > 1000, "{chart:?}: {inked}");
            let svg = render_svg(chart, &runs).expect("svg");
            assert!(svg.starts_with("<svg") || svg.contains("<svg"), "{chart:?}");
            assert!(svg.contains("frame") && svg.contains("<text"), "{chart:?}");
        }
        let svg = render_svg(Chart::Errors, &runs).expect("svg");
        assert!(svg.contains("a.jsonl: raw") && svg.contains("% of range"));
        // One run, no filtered pose, no times: still drawn.
        let bare: Vec<DetectRecord> = pred
            .iter()
            .map(|p| DetectRecord {
                elapsed_ms: f64::NAN,
                ..p.clone()
            })
            .collect();
        for chart in Chart::ALL {
            render_png(chart, &[Run::new("x", &gt, &bare, 1)]).expect("drawn");
            render_png(chart, &[Run::new("x", &gt, &[], 1)]).expect("drawn");
            render_png(chart, &[Run::new("x", &[], &[], 1)]).expect("drawn");
        }
    }
}
