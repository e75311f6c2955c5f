//! The `sectors` marker's stages (issue 25, in progress) on a 1280×720 frame: the quarter
//! frame, the vote for the fans' meeting point and the circles read at its peaks (over a
//! synthetic checker and three photographed grounds from `data/ground`), and the
//! correlation-coefficient match of a template in a region of interest round it.
//!
//!   cargo bench --bench sectors

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector2;
use std::hint::black_box;
use touchdown::image::{sample_bilinear, GrayImage};
use touchdown::markers::sectors::atm::{reduce4, Matcher};
use touchdown::markers::sectors::search::{
    read_at, vote_centres, ReadScratch, VoteParams, VoteScratch,
};
use touchdown::markers::sectors::SectorLayout;
use touchdown::sim::photo::GroundLibrary;

/// A 1280×720 frame: the ground (a photographed texture from `data/ground`, tiled, or with
/// `None` a synthetic one with a checker's straight edges) and the marker 240 px wide at
/// (700, 380), turned 30°.
fn frame(photo: Option<&GrayImage>) -> GrayImage {
    let px = 512;
    let print = SectorLayout { side_m: 1.0 }.texture(px);
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    GrayImage::from_fn(1280, 720, |x, y| {
        let (dx, dy) = (x as f64 - 700.0, y as f64 - 380.0);
        let (u, v) = (c * dx - s * dy, s * dx + c * dy);
        let (tu, tv) = (u / 240.0 * px as f64 + 255.5, v / 240.0 * px as f64 + 255.5);
        if tu < 0.0 || tv < 0.0 || tu > px as f64 - 1.0 || tv > px as f64 - 1.0 {
            if let Some(p) = photo {
                return p.view().at(x % p.width(), y % p.height());
            }
            let stripe = if (x / 37 + y / 53) % 2 == 0 { 60 } else { 0 };
            (90 + stripe + (x * 7 + y * 3) % 23) as u8
        } else {
            sample_bilinear(&print.view(), tu, tv).round() as u8
        }
    })
}

fn sectors(c: &mut Criterion) {
    let library = GroundLibrary::locate(None).expect("data/ground");
    let photos: Vec<(&str, GrayImage)> = ["gimp_rock.png", "mate_dune.jpg", "gimp_brick.png"]
        .iter()
        .map(|n| (*n, library.load(n).expect("a ground photo")))
        .collect();
    let mut g = c.benchmark_group("sectors");
    let (params, mut votes, mut peaks) =
        (VoteParams::default(), VoteScratch::default(), Vec::new());
    let mut scratch = ReadScratch::default();
    let mut small = GrayImage::default();
    // Each ground: the vote, then the peaks in turn until one reads as the marker (a
    // quarter-frame pixel's centre is at 4x + 1.5 in the frame).
    let grounds =
        std::iter::once(("checker", None)).chain(photos.iter().map(|(n, p)| (*n, Some(p))));
    let mut kept = None;
    for (name, photo) in grounds {
        let full = frame(photo);
        reduce4(&full.view(), &mut small);
        g.bench_function(format!("vote_centres_320x180_{name}"), |b| {
            b.iter(|| vote_centres(black_box(&small.view()), &params, &mut votes, &mut peaks))
        });
        vote_centres(&small.view(), &params, &mut votes, &mut peaks);
        let read = |scratch: &mut ReadScratch| {
            peaks.iter().enumerate().find_map(|(k, p)| {
                let guess = p.at * 4.0 + Vector2::new(1.5, 1.5);
                read_at(&full.view(), guess, (8.0, 360.0), scratch).map(|f| (k, guess, f))
            })
        };
        let (k, guess, found) = read(&mut scratch).expect("the marker");
        eprintln!(
            "sectors over {name}: {} peaks; peak {k} ({:.1}, {:.1}; votes {}, {} directions) \
             reads: centre ({:.2}, {:.2}) (truth 700, 380), side {:.1} px (240)",
            peaks.len(),
            guess.x,
            guess.y,
            peaks[k].votes,
            peaks[k].directions,
            found.centre.x,
            found.centre.y,
            found.side_px
        );
        g.bench_function(format!("read_each_peak_1280x720_{name}"), |b| {
            b.iter(|| read(&mut scratch))
        });
        if kept.is_none() {
            kept = Some((full, guess, found));
        }
    }
    let (full, guess, found) = kept.expect("the checker ground");
    reduce4(&full.view(), &mut small);
    g.bench_function("reduce4_1280x720", |b| {
        b.iter(|| reduce4(black_box(&full.view()), &mut small))
    });
    reduce4(&full.view(), &mut small);
    g.bench_function("read_at_1280x720", |b| {
        b.iter(|| read_at(black_box(&full.view()), guess, (8.0, 360.0), &mut scratch))
    });
    // Tracking: the template of the marker (its quarter-frame size) searched 8 px round.
    let side = (found.side_px / 4.0).round() as usize;
    let (cx, cy) = (
        (found.centre.x / 4.0) as usize,
        (found.centre.y / 4.0) as usize,
    );
    let template = GrayImage::from_fn(side, side, |x, y| {
        small.view().at(cx - side / 2 + x, cy - side / 2 + y)
    });
    let mut m = Matcher::default();
    let (x0, y0) = (cx - side / 2 - 8, cy - side / 2 - 8);
    g.bench_function("atm_roi_320x180", |b| {
        b.iter(|| {
            m.set_image(&small.view());
            m.best(&template.view(), (x0, y0), (x0 + 16, y0 + 16))
        })
    });
    g.finish();
}

criterion_group!(benches, sectors);
criterion_main!(benches);
