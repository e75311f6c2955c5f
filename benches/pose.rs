//! Pose solvers on exact and noisy correspondences of a square marker.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Vector2, Vector3};
use std::hint::black_box;
use touchdown::pose::isosceles::IsoscelesTriangle;
use touchdown::pose::p3p::solve_p3p;
use touchdown::pose::{
    refine_lm, solve_planar, solve_ransac, Correspondence, LmParams, RansacParams,
};

#[path = "common/mod.rs"]
mod common;

fn pose(c: &mut Criterion) {
    let cam = common::camera(1280);
    let truth = common::pose();
    let h = 0.375;
    let square: Vec<Vector3<f64>> = [(-h, h), (h, h), (h, -h), (-h, -h)]
        .iter()
        .map(|&(x, y)| Vector3::new(x, y, 0.0))
        .collect();
    let mut rng = touchdown::random::SplitMix64::new(5);
    let noisy =
        |pts: &[Vector3<f64>], rng: &mut touchdown::random::SplitMix64| -> Vec<Correspondence> {
            pts.iter()
                .map(|p| Correspondence {
                    marker_m: *p,
                    image_px: cam.project(&truth.apply(p)).unwrap()
                        + Vector2::new(rng.gaussian(), rng.gaussian()) * 0.3,
                })
                .collect()
        };
    let corrs = noisy(&square, &mut rng);
    let lm = LmParams::default();
    let best = solve_planar(&corrs, &cam, &lm).unwrap()[0];
    assert!((best.marker_to_camera.translation - truth.translation).norm() < 0.05);
    let cloud: Vec<Vector3<f64>> = (0..20)
        .map(|i| {
            Vector3::new(
                (i as f64 * 0.37).sin() * 0.4,
                (i as f64 * 0.61).cos() * 0.4,
                0.05 * (i % 3) as f64,
            )
        })
        .collect();
    let mut cloud_corrs = noisy(&cloud, &mut rng);
    for c in cloud_corrs.iter_mut().take(5) {
        c.image_px.x += 30.0;
    }
    let rp = RansacParams::default();
    let r = solve_ransac(&cloud_corrs, &cam, &rp, &lm).unwrap().unwrap();
    assert_eq!(r.inliers.iter().filter(|&&m| m).count(), 15);

    let mut g = c.benchmark_group("pose");
    g.bench_function("planar_ippe_lm_4pts", |b| {
        b.iter(|| solve_planar(black_box(&corrs), &cam, &lm))
    });
    g.bench_function("lm_refine_4pts", |b| {
        b.iter(|| refine_lm(black_box(&corrs), &cam, &truth, &lm))
    });
    let rays = [0, 1, 2].map(|i| truth.apply(&square[i]));
    let pts = [square[0], square[1], square[2]];
    g.bench_function("p3p", |b| {
        b.iter(|| solve_p3p(black_box(&pts), black_box(&rays)))
    });
    // Paper 002's isosceles P3P against the general one on the same three points: the leds
    // pattern's L, M, R (38 cm base) seen from the benchmarks' pose.
    let (l, m, r) = (
        Vector3::new(-0.19, 0.0, 0.01),
        Vector3::new(0.0, 0.13, 0.01),
        Vector3::new(0.19, 0.0, 0.01),
    );
    let tri = IsoscelesTriangle::new(l, m, r).unwrap();
    let leds = [l, m, r];
    let led_rays = leds.map(|p| truth.apply(&p));
    let iso = tri.solve(&led_rays[0], &led_rays[1], &led_rays[2]);
    let general = solve_p3p(&leds, &led_rays);
    let close =
        |s: &touchdown::geometry::MarkerToCamera| (s.translation - truth.translation).norm() < 1e-9;
    assert!(iso.iter().any(close) && general.iter().any(close));
    g.bench_function("p3p_general_leds", |b| {
        b.iter(|| solve_p3p(black_box(&leds), black_box(&led_rays)))
    });
    g.bench_function("p3p_isosceles_leds", |b| {
        b.iter(|| {
            let [a, b_, c] = black_box(&led_rays);
            tri.solve(a, b_, c)
        })
    });
    g.bench_function("ransac_p3p_20pts_25pct_outliers", |b| {
        b.iter(|| solve_ransac(black_box(&cloud_corrs), &cam, &rp, &lm))
    });
    g.finish();
}

criterion_group!(benches, pose);
criterion_main!(benches);
