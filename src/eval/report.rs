//! `touchdown eval --report DIR` and `touchdown demo --report DIR`: a run's results as one
//! self-contained page, `DIR/index.html` (inline CSS and SVG, no script, no network), with the
//! thumbnails of its worst frames beside it in `DIR/frames/`:
//!
//! - the summary table ([`super::table_rows`], the same cells as `eval`'s markdown), one column
//!   per prediction file;
//! - the charts of [`super::plots`], every run in each;
//! - per run, its worst frames: the misses (the biggest marker first), the false detections and
//!   the largest position errors, each a thumbnail with the true centre (green cross), the
//!   detected centre (red cross) and the keypoints (orange rings) drawn on it where the frames
//!   are at hand (`--frames DIR`, or the demo's own renders), a card of numbers otherwise;
//! - the command line and the version that made it.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::plots::{render_svg, Chart, PlotError, Run};
use super::{center_error, pose_of, table_rows, EvalReport, TP_RADIUS_DIVISOR};
use crate::image::draw::{draw_circle, draw_cross};
use crate::image::{interpolate, save_rgb, ImageIoError, RgbImage};
use crate::io::{DetectRecord, GtRecord};

/// Worst frames shown per run and kind (misses, false detections, largest errors).
pub const WORST_PER_KIND: usize = 3;
/// Longest side of a thumbnail, pixels.
pub const THUMB_PX: usize = 240;

/// The report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A chart failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// A thumbnail could not be saved.
    #[error(transparent)]
    Image(#[from] ImageIoError),
    /// The folder or the page could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// Where.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// One prediction file of the report.
pub struct ReportRun<'a> {
    /// Its name (the column's heading, the legends').
    pub name: &'a str,
    /// Its lines.
    pub predictions: &'a [DetectRecord],
    /// Its scores.
    pub report: &'a EvalReport,
}

/// What the page says about how it was made.
pub struct ReportContext<'a> {
    /// The heading.
    pub title: &'a str,
    /// The command line that made it.
    pub command: &'a str,
    /// The marker's rotational symmetry (2 for the helipad), for the rotation errors.
    pub symmetry: usize,
}

/// Where a frame's pixels come from: its ground-truth line in, its image out (`Err` says why
/// not: a missing file, say; the card then shows without the image).
pub type FrameSource<'a> = dyn Fn(&GtRecord) -> Result<RgbImage, String> + 'a;

/// Why a frame is among the worst.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Missed,
    False,
    Error,
}

/// A frame picked for the strip.
struct Worst<'a> {
    kind: Kind,
    gt: &'a GtRecord,
    pred: Option<&'a DetectRecord>,
    detail: String,
}

/// The worst frames of one run: up to [`WORST_PER_KIND`] misses (biggest marker first), false
/// detections (farthest first) and true positives with the largest position error.
fn worst_frames<'a>(gt: &'a [GtRecord], pred: &'a [DetectRecord]) -> Vec<Worst<'a>> {
    let by_frame: HashMap<usize, &DetectRecord> = pred.iter().map(|p| (p.frame, p)).collect();
    let (mut missed, mut false_, mut errors) = (Vec::new(), Vec::new(), Vec::new());
    for g in gt {
        let p = by_frame.get(&g.frame).copied();
        let found = p.filter(|p| p.detected);
        let distance = found.and_then(|p| center_error(g, p));
        let within = distance.is_some_and(|d| d <= g.marker_diag_px / TP_RADIUS_DIVISOR);
        match (g.detected, found) {
            (true, None) => missed.push((g.marker_diag_px, g, p)),
            (true, Some(f)) if within => {
                let truth = pose_of(&g.rvec, &g.tvec);
                if let (Some(t), Some(e)) = (truth, pose_of(&f.rvec, &f.tvec)) {
                    let pct =
                        100.0 * (e.translation - t.translation).norm() / t.range_m().max(1e-9);
                    errors.push((pct, g, found));
                }
            }
            // Found where a marker too little in view lies: neither true nor false.
            (false, Some(_)) if within && g.visible_fraction > 0.0 => {}
            (_, Some(_)) => false_.push((distance.unwrap_or(f64::INFINITY), g, found)),
            (false, None) => {}
        }
    }
    let mut out = Vec::new();
    for (kind, mut list) in [
        (Kind::Missed, missed),
        (Kind::False, false_),
        (Kind::Error, errors),
    ] {
        list.sort_by(|a, b| b.0.total_cmp(&a.0));
        for (value, g, p) in list.into_iter().take(WORST_PER_KIND) {
            let detail = match kind {
                Kind::Missed => format!("missed, the marker {value:.0} px across"),
                Kind::False if g.detected && value.is_finite() => {
                    format!("false: {value:.0} px from the marker")
                }
                Kind::False => "false: no marker in view".to_owned(),
                Kind::Error => format!("position error {value:.2}% of range"),
            };
            out.push(Worst {
                kind,
                gt: g,
                pred: p,
                detail,
            });
        }
    }
    out
}

/// A square around the place of interest, cut from `frame` and scaled to [`THUMB_PX`], with
/// the true centre, the detected centre and the keypoints drawn on it.
fn thumbnail(frame: &RgbImage, w: &Worst<'_>) -> RgbImage {
    let detected = w.pred.and_then(|p| p.center_px);
    let focus = match (w.kind, w.gt.center_px, detected) {
        (Kind::False, _, Some(d)) => d,
        (_, Some(c), _) => c,
        (_, None, Some(d)) => d,
        _ => [frame.width() as f64 / 2.0, frame.height() as f64 / 2.0],
    };
    let half =
        (1.2 * w.gt.marker_diag_px).clamp(60.0, 0.5 * frame.width().max(frame.height()) as f64);
    let side = (2.0 * half)
        .min(frame.width() as f64)
        .min(frame.height() as f64)
        .max(1.0);
    let x0 = (focus[0] - side / 2.0).clamp(0.0, (frame.width() as f64 - side).max(0.0));
    let y0 = (focus[1] - side / 2.0).clamp(0.0, (frame.height() as f64 - side).max(0.0));
    let scale = THUMB_PX as f64 / side;
    let mut out = RgbImage::from_fn(THUMB_PX, THUMB_PX, |c, r| {
        let (x, y) = (
            x0 + (c as f64 + 0.5) / scale - 0.5,
            y0 + (r as f64 + 0.5) / scale - 0.5,
        );
        bilinear(frame, x, y)
    });
    let at = |p: [f64; 2]| {
        (
            (p[0] - x0 + 0.5) * scale - 0.5,
            (p[1] - y0 + 0.5) * scale - 0.5,
        )
    };
    if let Some(points) = w.pred.and_then(|p| p.keypoints_px.as_ref()) {
        for &p in points {
            draw_circle(&mut out, at(p), 3.5, [255, 150, 0]);
        }
    }
    if let Some(c) = w.gt.center_px {
        draw_cross(&mut out, at(c), 8.0, [0, 220, 0]);
    }
    if let Some(d) = detected {
        draw_cross(&mut out, at(d), 6.0, [240, 30, 30]);
    }
    out
}

fn bilinear(img: &RgbImage, x: f64, y: f64) -> [u8; 3] {
    let (w, h) = (img.width(), img.height());
    if w == 0 || h == 0 {
        return [0, 0, 0];
    }
    let x = x.clamp(0.0, (w - 1) as f64);
    let y = y.clamp(0.0, (h - 1) as f64);
    let (c0, r0) = (x.floor() as usize, y.floor() as usize);
    let (c1, r1) = ((c0 + 1).min(w - 1), (r0 + 1).min(h - 1));
    let (fx, fy) = (x - c0 as f64, y - r0 as f64);
    let px = |c, r| img.get(c, r).unwrap_or([0, 0, 0]);
    let (a, b, c, d) = (px(c0, r0), px(c1, r0), px(c0, r1), px(c1, r1));
    std::array::from_fn(|k| {
        let v = interpolate(a[k].into(), b[k].into(), c[k].into(), d[k].into(), fx, fy);
        v.round().clamp(0.0, 255.0) as u8
    })
}

/// Text made safe for HTML.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

const STYLE: &str = "body{font-family:'DejaVu Sans',Verdana,sans-serif;margin:24px auto;max-width:1040px;\
color:#222;background:#fafafa}h1{font-size:22px;margin-bottom:4px}h2{font-size:18px;margin-top:32px;\
border-bottom:1px solid #ccc}p.meta{color:#555;font-size:13px}code{background:#eee;padding:1px 4px;\
border-radius:3px}table.summary{border-collapse:collapse;font-size:13px;background:#fff}\
table.summary th,table.summary td{border:1px solid #ccc;padding:4px 8px;text-align:left}\
table.summary td{font-variant-numeric:tabular-nums}figure{margin:12px 0;background:#fff;\
border:1px solid #ddd}figure svg{display:block;max-width:100%;height:auto}figcaption{font-size:13px;\
padding:4px 8px;color:#555}.strip{display:flex;flex-wrap:wrap;gap:10px}.card{background:#fff;\
border:1px solid #ddd;width:242px;font-size:12px}.card img{display:block;width:240px;height:240px}\
.card .what{padding:4px 6px}.missed{border-top:4px solid #f59614}.false{border-top:4px solid #dc2828}\
.error{border-top:4px solid #2864e6}.none{color:#777;font-size:13px}";

/// Writes `dir/index.html` (and `dir/frames/` where there are thumbnails) for `runs` against
/// `gt`; returns the page's path.
pub fn write_report(
    dir: &Path,
    gt: &[GtRecord],
    runs: &[ReportRun<'_>],
    context: &ReportContext<'_>,
    frames: Option<&FrameSource<'_>>,
) -> Result<PathBuf, ReportError> {
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| ReportError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mut html = String::new();
    let reports: Vec<EvalReport> = runs.iter().map(|r| r.report.clone()).collect();
    let positives = gt.iter().filter(|g| g.detected).count();
    let _ = write!(
        html,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>{title}</title><style>{STYLE}</style></head><body>\n\
         <h1>{title}</h1>\n<p class=\"meta\">{frames} frames, {positives} with the marker; \
         made by touchdown {version} with <code>{command}</code></p>\n",
        title = escape(context.title),
        frames = gt.len(),
        version = env!("CARGO_PKG_VERSION"),
        command = escape(context.command),
    );
    html.push_str("<h2>Summary</h2>\n<table class=\"summary\"><thead><tr><th>metric</th>");
    for r in runs {
        let _ = write!(html, "<th>{}</th>", escape(r.name));
    }
    html.push_str("</tr></thead><tbody>\n");
    for (label, cells) in table_rows(&reports) {
        let _ = write!(html, "<tr><th scope=\"row\">{}</th>", escape(&label));
        for cell in cells {
            let _ = write!(html, "<td>{}</td>", escape(&cell));
        }
        html.push_str("</tr>\n");
    }
    html.push_str("</tbody></table>\n");
    let plot_runs: Vec<Run> = runs
        .iter()
        .map(|r| Run::new(r.name, gt, r.predictions, context.symmetry))
        .collect();
    html.push_str("<h2>Charts</h2>\n");
    for chart in Chart::ALL {
        let svg = render_svg(chart, &plot_runs)?;
        let body = match svg.find("<svg") {
            Some(at) => &svg[at..],
            None => svg.as_str(),
        };
        let _ = writeln!(
            html,
            "<figure id=\"{}\">{body}<figcaption>{}</figcaption></figure>",
            chart.stem(),
            escape(chart.description())
        );
    }
    html.push_str(
        "<h2>Worst frames</h2>\n<p class=\"meta\">Green cross: the true centre; red \
         cross: the detected centre; orange rings: the keypoints the pose was solved from.</p>\n",
    );
    let thumbs = dir.join("frames");
    let mut made_thumbs = false;
    for (k, run) in runs.iter().enumerate() {
        let worst = worst_frames(gt, run.predictions);
        let _ = writeln!(html, "<h3>{}</h3>", escape(run.name));
        if worst.is_empty() {
            html.push_str("<p class=\"none\">No miss, no false detection, no pose to show.</p>\n");
            continue;
        }
        html.push_str("<div class=\"strip\">\n");
        for w in &worst {
            let class = match w.kind {
                Kind::Missed => "missed",
                Kind::False => "false",
                Kind::Error => "error",
            };
            let image = match frames.map(|load| load(w.gt)) {
                Some(Ok(frame)) => {
                    if !made_thumbs {
                        std::fs::create_dir_all(&thumbs).map_err(io(&thumbs))?;
                        made_thumbs = true;
                    }
                    let name = format!("run{k}_frame_{:05}_{class}.png", w.gt.frame);
                    save_rgb(&thumbs.join(&name), &thumbnail(&frame, w))?;
                    format!(
                        "<img src=\"frames/{name}\" alt=\"frame {} of {}\">",
                        w.gt.frame,
                        escape(run.name)
                    )
                }
                Some(Err(why)) => format!("<div class=\"what none\">{}</div>", escape(&why)),
                None => String::new(),
            };
            let _ = writeln!(
                html,
                "<div class=\"card {class}\">{image}<div class=\"what\">frame {} ({}): {}</div></div>",
                w.gt.frame,
                escape(&w.gt.source),
                escape(&w.detail)
            );
        }
        html.push_str("</div>\n");
    }
    if frames.is_none() {
        html.push_str(
            "<p class=\"none\">Give the frames' folder (<code>--frames DIR</code>) to see them.</p>\n",
        );
    }
    html.push_str("</body></html>\n");
    let page = dir.join("index.html");
    std::fs::write(&page, html).map_err(io(&page))?;
    Ok(page)
}

/// A frame source reading `folder/SOURCE` (the ground truth's file name of the frame).
pub fn frames_in(folder: &Path) -> impl Fn(&GtRecord) -> Result<RgbImage, String> + '_ {
    move |g: &GtRecord| crate::image::load_rgb(&folder.join(&g.source)).map_err(|e| e.to_string())
}

/// The command line this process was started with, quoted where a word needs it.
pub fn command_line() -> String {
    std::env::args()
        .enumerate()
        .map(|(i, a)| {
            let a = if i == 0 {
                Path::new(&a)
                    .file_name()
                    .map_or(a.clone(), |n| n.to_string_lossy().into_owned())
            } else {
                a
            };
            if !a.is_empty()
                && a.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+".contains(c))
            {
                a
            } else {
                format!("'{}'", a.replace('\'', "'\\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::evaluate;

    fn gt(frame: usize, detected: bool) -> GtRecord {
        GtRecord {
            frame,
            source: format!("frame_{frame:05}.png"),
            time_s: frame as f64 / 15.0,
            detected,
            center_px: Some([60.0, 40.0]),
            direction_deg: Some(0.0),
            rvec: Some([3.1, 0.0, 0.0]),
            tvec: Some([0.0, 0.0, 4.0]),
            marker_diag_px: 40.0,
            visible_fraction: if detected { 1.0 } else { 0.0 },
        }
    }

    #[test]
    fn the_page_holds_the_table_the_charts_and_the_worst_frames() {
        let truth: Vec<GtRecord> = (0..12).map(|i| gt(i, i < 10)).collect();
        // Frames 0–5 found (frame 3 off by 2 cm), 6–9 missed, 10 a false detection.
        let pred: Vec<DetectRecord> = truth
            .iter()
            .map(|g| DetectRecord {
                frame: g.frame,
                source: g.source.clone(),
                detected: g.frame < 6 || g.frame == 10,
                center_px: (g.frame < 6 || g.frame == 10).then_some([61.0, 40.0]),
                direction_deg: Some(0.0),
                rvec: g.rvec,
                tvec: Some([if g.frame == 3 { 0.02 } else { 0.001 }, 0.0, 4.0]),
                reproj_err_px: Some(0.1),
                elapsed_ms: 1.5,
                keypoints_px: Some(vec![[50.0, 30.0], [70.0, 30.0]]),
                filtered: None,
                notes: Default::default(),
                error: None,
            })
            .collect();
        let report = evaluate("run <a>", &truth, &pred).expect("scored");
        let dir = tempfile::tempdir().expect("tmp");
        let frame = RgbImage::filled(120, 80, [90, 120, 150]);
        let source = |_: &GtRecord| Ok(frame.clone());
        let page = write_report(
            dir.path(),
            &truth,
            &[ReportRun {
                name: "run <a>",
                predictions: &pred,
                report: &report,
            }],
            &ReportContext {
                title: "test",
                command: "touchdown eval --gt 'a b'",
                symmetry: 1,
            },
            Some(&source),
        )
        .expect("written");
        let html = std::fs::read_to_string(&page).expect("read");
        assert!(html.contains("<th>run &lt;a&gt;</th>"));
        assert!(html.contains("<td>6 / 1 / 4</td>"), "TP / FP / FN");
        assert!(html.contains("touchdown eval --gt &#39;a b&#39;"));
        assert_eq!(html.matches("<svg").count(), Chart::ALL.len());
        // Three misses (of four), the false one, three errors: each with its thumbnail.
        assert_eq!(html.matches("class=\"card missed\"").count(), 3);
        assert_eq!(html.matches("class=\"card false\"").count(), 1);
        assert_eq!(html.matches("class=\"card error\"").count(), 3);
        for src in html.split("src=\"").skip(1) {
            let file = &src[..src.find('"').expect("closed")];
            assert!(dir.path().join(file).is_file(), "{file}");
        }
        assert!(html.contains("frame 3 (frame_00003.png): position error 0.50% of range"));
        assert!(!html.contains("<script"));
    }

    #[test]
    fn a_missing_frame_leaves_a_card_that_says_why() {
        let truth = vec![gt(0, true)];
        // Not found, and no time given (another system's line).
        let pred = vec![DetectRecord {
            elapsed_ms: f64::NAN,
            ..DetectRecord::skipped(0, String::new(), None)
        }];
        let report = evaluate("x", &truth, &pred).expect("scored");
        let dir = tempfile::tempdir().expect("tmp");
        let missing = dir.path().join("nowhere");
        let source = frames_in(&missing);
        let page = write_report(
            dir.path(),
            &truth,
            &[ReportRun {
                name: "x",
                predictions: &pred,
                report: &report,
            }],
            &ReportContext {
                title: "t",
                command: "c",
                symmetry: 1,
            },
            Some(&source),
        )
        .expect("written");
        let html = std::fs::read_to_string(page).expect("read");
        assert!(html.contains("class=\"card missed\""));
        assert!(
            html.contains("nowhere"),
            "the card says which file is missing"
        );
        assert!(html.contains("<td>–"), "no times: a dash");
    }
}
