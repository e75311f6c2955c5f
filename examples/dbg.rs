use nalgebra::Vector3;
use touchdown::detector::{Detector, DetectorParams};
use touchdown::geometry::MarkerToCamera;
use touchdown::markers::Family;
use touchdown::sim::{frame_truth, CameraPreset, Ground, Renderer, Scene, SensorParams};
fn main() {
    let a: Vec<f64> = std::env::args()
        .skip(1)
        .map(|s| s.parse().unwrap())
        .collect();
    let (d, tilt, yaw) = (a[0], a[1].to_radians(), a[2].to_radians());
    let camera = if std::env::var("PIN").is_ok() {
        touchdown::geometry::Camera::from_hfov(640, 480, 75.0).unwrap()
    } else {
        CameraPreset::Global640.camera().unwrap()
    };
    let camera_t = camera.clone();
    let pos = Vector3::new(d * tilt.sin(), 0.0, d * tilt.cos());
    let up = Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
    let truth = MarkerToCamera::look_at(&pos, &Vector3::zeros(), &up).unwrap();
    let family = Family::Square.build(1.0).unwrap();
    let scene = Scene::with_marker(family.as_ref(), 2048, Ground::Grass, 7);
    let img = Renderer::new(camera.clone(), 3).render(&scene, &truth, &SensorParams::default(), 1);
    touchdown::image::save_gray(std::path::Path::new("/tmp/dbg/frame.png"), &img).unwrap();
    let ft = frame_truth(&camera, &truth, 1.0);
    let row: Vec<u8> = (296..310).map(|c| img.get(c, 239).unwrap()).collect();
    println!("row239 296..310 {:?}", row);
    println!("truth {:?}", ft);
    let mut det = Detector::new(
        Family::Square.build(1.0).unwrap(),
        camera,
        DetectorParams::default(),
    )
    .unwrap();
    let r = det.detect(&img.view()).unwrap();
    println!(
        "cands {} ident {} det {:?}",
        r.candidates,
        r.identified,
        r.detection
            .as_ref()
            .map(|d| (d.center_px, d.estimate.reproj_err_px))
    );
    if let Some(d) = &r.detection {
        println!(
            "range est {:.4} true {:.4}",
            d.estimate.marker_to_camera.translation.norm(),
            truth.translation.norm()
        );
        for c in &d.correspondences {
            println!(
                "corner {:?} true {:?}",
                c.image_px,
                camera_t.project(&truth.apply(&c.marker_m))
            );
        }
    }
    println!("{:?}", r.timings);
    let fam = Family::Square.build(1.0).unwrap();
    let mut scratch = touchdown::markers::Scratch::default();
    let mut cands = Vec::new();
    fam.candidates(&img.view(), &mut scratch, &mut cands);
    for c in &cands {
        println!(
            "cand {:?} -> {:?}",
            c,
            fam.identify(&img.view(), c).map(|i| i.score)
        );
    }
    touchdown::image::save_gray(std::path::Path::new("/tmp/dbg/bin.png"), &scratch.binary).unwrap();
    let crop = |im: &touchdown::image::GrayImage, name: &str| {
        let a: Vec<usize> = std::env::var("CROP")
            .unwrap_or("300,250,120".into())
            .split(',')
            .map(|x| x.parse().unwrap())
            .collect();
        let z = 4;
        let out = touchdown::image::GrayImage::from_fn(a[2] * z, a[2] * z, |c, r| {
            im.get(a[0] + c / z, a[1] + r / z).unwrap_or(0)
        });
        touchdown::image::save_gray(std::path::Path::new(name), &out).unwrap();
    };
    crop(&scratch.binary, "/tmp/dbg/crop.png");
    crop(&img, "/tmp/dbg/cropf.png");
    let cs = &scratch.contours;
    for i in 0..cs.contours.len() {
        let info = cs.contours[i];
        if info.end - info.start < 200 {
            continue;
        }
        let pts = cs.points_of(i);
        let mut st = Vec::new();
        let mut out = Vec::new();
        touchdown::imgproc::polygon::approx_polygon_closed(
            pts,
            0.03 * pts.len() as f64,
            &mut st,
            &mut out,
        );
        let minx = pts.iter().map(|p| p.0).min().unwrap();
        let maxx = pts.iter().map(|p| p.0).max().unwrap();
        if std::env::var("DUMP").is_ok() && i == 433 {
            for p in pts {
                eprintln!("{} {}", p.0, p.1);
            }
        }
        println!(
            "contour {i} hole {} parent {:?} len {} x {minx}..{maxx} poly {:?}",
            info.is_hole,
            info.parent,
            pts.len(),
            out.iter().map(|&k| pts[k]).collect::<Vec<_>>()
        );
    }
}
#[allow(dead_code)]
fn unused() {}
