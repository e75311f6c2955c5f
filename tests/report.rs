//! `touchdown eval --report`: the page of a rendered flight opened in headless Chromium, its
//! images all there, its table the numbers of `eval --json`; another system's output in the
//! contract's fields alone scored beside ours.
//!
//! Needs Chromium (Debian's `chromium`; `.ci/run` installs it; `TOUCHDOWN_CHROMIUM` names
//! another binary): without it the test fails and says so.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn touchdown(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(args)
        .output()
        .expect("binary runs");
    assert!(
        out.status.success(),
        "touchdown {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn chromium() -> PathBuf {
    if let Some(p) = std::env::var_os("TOUCHDOWN_CHROMIUM") {
        return PathBuf::from(p);
    }
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        let found = Command::new(name)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success());
        if found {
            return PathBuf::from(name);
        }
    }
    panic!(
        "headless Chromium is needed to check the report (apt-get install chromium, as .ci/run \
         does; or TOUCHDOWN_CHROMIUM=/path/to/chrome)"
    );
}

/// The cells of the summary table: (row label, cells).
fn table(html: &str) -> Vec<(String, Vec<String>)> {
    let body = &html[html.find("<tbody>").expect("table")..html.find("</tbody>").expect("end")];
    body.split("<tr>")
        .skip(1)
        .map(|row| {
            let label = between(row, "<th scope=\"row\">", "</th>");
            let cells = row
                .split("<td>")
                .skip(1)
                .map(|c| unescape(&c[..c.find("</td>").expect("cell")]))
                .collect();
            (unescape(label), cells)
        })
        .collect()
}

fn between<'a>(text: &'a str, open: &str, close: &str) -> &'a str {
    let start = text.find(open).expect("open") + open.len();
    &text[start..start + text[start..].find(close).expect("close")]
}

fn unescape(text: &str) -> String {
    text.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&#39;", "'")
        .replace("&amp;", "&")
}

fn stat_cell(v: &Value, digits: usize) -> String {
    if v.is_null() {
        return "–".into();
    }
    let f = |k: &str| v[k].as_f64().expect("number");
    format!(
        "{:.d$} / {:.d$} / {:.d$}",
        f("mean"),
        f("median"),
        f("p95"),
        d = digits
    )
}

#[test]
fn the_report_opens_in_chromium_with_every_image_and_evals_numbers() {
    let browser = chromium();
    let dir = tempfile::tempdir().expect("tmp");
    let flight = dir.path().join("flight");
    touchdown(&[
        "sim",
        "--scenario",
        "occlusion",
        "--family",
        "square",
        "--frames",
        "30",
        "--output",
        s(&flight),
    ]);
    let camera = flight.join("camera.yaml");
    let ours = touchdown(&[
        "detect",
        "--family",
        "square",
        "--side-m",
        "1",
        "--track",
        "--camera",
        s(&camera),
        s(&flight),
    ]);
    let det = dir.path().join("det.jsonl");
    std::fs::write(&det, &ours.stdout).expect("write");
    // Another system's output with the contract's required fields and a centre only (as an
    // ArUco run might be written): scored where it has values, "–" where not.
    let peer = dir.path().join("peer.jsonl");
    let lines: Vec<String> = String::from_utf8(ours.stdout.clone())
        .expect("utf-8")
        .lines()
        .map(|l| {
            let v: Value = serde_json::from_str(l).expect("json");
            serde_json::json!({
                "frame": v["frame"],
                "detected": v["detected"],
                "center_px": v["center_px"],
            })
            .to_string()
        })
        .collect();
    std::fs::write(&peer, lines.join("\n") + "\n").expect("write");
    let gt = flight.join("gt.jsonl");
    let report = dir.path().join("report");
    let json = touchdown(&[
        "eval",
        "--gt",
        s(&gt),
        "--json",
        "--report",
        s(&report),
        "--frames",
        s(&flight),
        s(&det),
        s(&peer),
    ]);
    let reports: Value = serde_json::from_slice(&json.stdout).expect("eval --json");
    let page = report.join("index.html");
    let html = std::fs::read_to_string(&page).expect("index.html");

    // Self-contained: inline SVG charts, no script, nothing from the network; every image
    // it names is beside it.
    assert_eq!(html.matches("<svg").count(), 5, "the five charts inline");
    assert!(!html.contains("<script"));
    for remote in ["src=\"http", "href=\"http", "url(http", "@import"] {
        assert!(!html.contains(remote), "the page loads {remote}…");
    }
    let images: Vec<&str> = html
        .split("<img src=\"")
        .skip(1)
        .map(|rest| &rest[..rest.find('"').expect("closed")])
        .collect();
    assert!(!images.is_empty(), "occlusion has misses to show");
    for img in &images {
        let file = report.join(img);
        let thumb = touchdown::image::load_rgb(&file).expect("a thumbnail that decodes");
        assert_eq!((thumb.width(), thumb.height()), (240, 240), "{img}");
    }

    // The table says what eval --json says.
    let rows = table(&html);
    let cell = |label: &str, k: usize| -> String {
        rows.iter()
            .find(|(l, _)| l == label)
            .unwrap_or_else(|| panic!("row {label}"))
            .1[k]
            .clone()
    };
    for (k, r) in reports.as_array().expect("two reports").iter().enumerate() {
        let n = |key: &str| r[key].as_u64().expect("count");
        let f = |key: &str| r[key].as_f64().expect("number");
        assert_eq!(
            cell("TP / FP / FN", k),
            format!("{} / {} / {}", n("tp"), n("fp"), n("fn_"))
        );
        assert_eq!(
            cell("precision / recall / F1", k),
            format!(
                "{:.3} / {:.3} / {:.3}",
                f("precision"),
                f("recall"),
                f("f1")
            )
        );
        assert_eq!(
            cell("CLE px (mean / median / p95)", k),
            stat_cell(&r["cle_px"], 3)
        );
        assert_eq!(
            cell("position error % of range", k),
            stat_cell(&r["position_err_pct"], 2)
        );
        assert_eq!(
            cell("elapsed ms (mean / median / p95)", k),
            stat_cell(&r["elapsed_ms"], 2)
        );
    }
    // The peer has a centre and nothing else: found, scored by its centre; no pose, no times.
    assert_eq!(reports[1]["tp"], reports[0]["tp"]);
    assert!(reports[1]["position_err_m"].is_null() && reports[1]["elapsed_ms"].is_null());
    assert_eq!(cell("elapsed ms (mean / median / p95)", 1), "–");

    // Chromium loads it without an error and draws it.
    let shot = dir.path().join("shot.png");
    let out = Command::new(&browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--enable-logging=stderr",
            "--v=0",
            "--hide-scrollbars",
            "--window-size=1100,2400",
            &format!("--screenshot={}", s(&shot)),
            &format!("file://{}", s(&page)),
        ])
        .env("HOME", dir.path())
        .output()
        .expect("chromium runs");
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "chromium failed: {log}");
    for bad in ["ERR_FILE_NOT_FOUND", "Failed to load resource", "Uncaught"] {
        assert!(!log.contains(bad), "the page logged {bad}: {log}");
    }
    let png = touchdown::image::load_rgb(&shot).expect("a screenshot");
    let inked = png
        .as_slice()
        .iter()
        .filter(|p| p.iter().any(|&c| c < 200))
        .count();
    assert!(
        inked > png.as_slice().len() / 50,
        "the screenshot shows the page ({inked} dark pixels)"
    );
}
