//! Target 5 (part): `eval`'s ground-truth and prediction files, their lines parsed, scored,
//! tabled and charted (the report's SVG). The input is the truth's text, a NUL, then the
//! predictions' text.
use touchdown::eval::plots::{render_svg, Chart, Run};
use touchdown::eval::{evaluate_with_symmetry, markdown_table};
use touchdown::io::{DetectRecord, GtRecord};

fn lines<T: for<'de> serde::Deserialize<'de>>(text: &str) -> Option<Vec<T>> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).ok())
        .collect()
}

fn main() {
    afl::fuzz!(|data: &[u8]| {
        let Ok(text) = std::str::from_utf8(data) else {
            return;
        };
        let (gt_text, pred_text) = text.split_once('\0').unwrap_or((text, ""));
        let (Some(gt), Some(pred)) = (lines::<GtRecord>(gt_text), lines::<DetectRecord>(pred_text))
        else {
            return;
        };
        for symmetry in [1, 2] {
            let Ok(report) = evaluate_with_symmetry("fuzz", &gt, &pred, symmetry) else {
                continue;
            };
            let _ = markdown_table(&[report]);
            if gt.len() <= 64 {
                let runs = [Run::new("fuzz", &gt, &pred, symmetry)];
                for chart in Chart::ALL {
                    let _ = render_svg(chart, &runs);
                }
            }
        }
    });
}
