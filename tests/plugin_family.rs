//! A marker family written outside the crate: a white disc on a black board, its keypoints the
//! disc's centre and four rim points. It implements the public trait with its own candidate and
//! scratch types, and runs through the `Detector` and the tracker like a built-in family: the
//! proof that a family needs nothing of the shared code beyond what it is lent.

use nalgebra::{Vector2, Vector3};
use touchdown::detector::DetectError;
use touchdown::detector::{Detector, DetectorParams};
use touchdown::geometry::{Camera, MarkerToCamera};
use touchdown::image::{BayerPattern, FrameView, GrayImage};
use touchdown::imgproc::edges::linear_light_table;
use touchdown::imgproc::threshold::otsu_threshold;
use touchdown::markers::{plug, Identified, Input, MarkerFamily, NoteValue, Notes, Reads, Scratch};
use touchdown::pose::Correspondence;
use touchdown::sim::{
    ColorMode, FrameExtras, Ground, RenderedImage, Renderer, Scene, SensorParams,
};
use touchdown::tracking::{PoseTracker, TrackParams};

/// Disc radius as a fraction of the board's side.
const RADIUS_RATIO: f64 = 0.3;

struct Disc {
    side_m: f64,
    keypoints_m: Vec<Vector3<f64>>,
    reads: Reads,
}

impl Disc {
    fn new(side_m: f64, reads: Reads) -> Self {
        let r = RADIUS_RATIO * side_m;
        // Centre, then the rim at +x, −y, −x, +y: in a view straight down with no yaw, image
        // right, down, left and up from the centre.
        let keypoints_m = [(0.0, 0.0), (r, 0.0), (0.0, -r), (-r, 0.0), (0.0, r)]
            .map(|(x, y)| Vector3::new(x, y, 0.0))
            .to_vec();
        Self {
            side_m,
            keypoints_m,
            reads,
        }
    }
}

/// The bounding box of a bright blob, pixels.
#[derive(Clone, Copy, Debug)]
struct Blob {
    c0: usize,
    r0: usize,
    c1: usize,
    r1: usize,
}

/// The family's own per-frame state: the frame's Otsu level, how many blobs it saw, and the
/// kind of colour frame it was given.
#[derive(Clone, Debug, Default)]
struct DiscScratch {
    level: u8,
    blobs: usize,
    colour: Option<&'static str>,
}

impl MarkerFamily for Disc {
    type Candidate = Blob;
    type Scratch = DiscScratch;

    fn name(&self) -> &'static str {
        "disc"
    }

    fn side_m(&self) -> f64 {
        self.side_m
    }

    fn texture(&self, px: usize) -> GrayImage {
        let half = px as f64 / 2.0;
        GrayImage::from_fn(px, px, |c, r| {
            let (x, y) = (c as f64 + 0.5 - half, r as f64 + 0.5 - half);
            if (x * x + y * y).sqrt() <= RADIUS_RATIO * px as f64 {
                255
            } else {
                0
            }
        })
    }

    fn svg(&self) -> String {
        String::new()
    }

    fn keypoints_m(&self) -> &[Vector3<f64>] {
        &self.keypoints_m
    }

    fn reads(&self) -> Reads {
        self.reads
    }

    fn candidates(
        &self,
        input: &Input<'_>,
        scratch: &mut Scratch<DiscScratch>,
        out: &mut Vec<Blob>,
    ) {
        // Colour, where the family reads it, comes as it was given, of the gray view's size.
        scratch.own.colour = input.colour.map(|c| {
            assert_eq!(
                (c.width(), c.height()),
                (input.gray.width(), input.gray.height())
            );
            match c {
                FrameView::Rgb(_) => "rgb",
                FrameView::Bayer(..) => "bayer",
                FrameView::Gray(_) => "gray",
            }
        });
        let frame = &input.gray;
        // The shared buffers: a binary image and its contours.
        let level = otsu_threshold(frame);
        scratch.own.level = level;
        scratch.binary.resize(frame.width(), frame.height());
        for r in 0..frame.height() {
            let (src, dst) = (frame.row(r), scratch.binary.row_mut(r));
            for (d, s) in dst.iter_mut().zip(src) {
                *d = if *s > level { 255 } else { 0 };
            }
        }
        scratch.contours.find(&scratch.binary.view());
        for i in 0..scratch.contours.contours.len() {
            if scratch.contours.contours[i].is_hole {
                continue;
            }
            let pts = scratch.contours.points_of(i);
            let (mut c0, mut r0, mut c1, mut r1) = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
            for &(c, r) in pts {
                (c0, r0, c1, r1) = (c0.min(c), r0.min(r), c1.max(c), r1.max(r));
            }
            let border = c0 <= 1 || r0 <= 1 || c1 + 2 >= frame.width() as i32;
            if c1 - c0 >= 8 && r1 - r0 >= 8 && !border && r1 + 2 < frame.height() as i32 {
                out.push(Blob {
                    c0: c0 as usize,
                    r0: r0 as usize,
                    c1: c1 as usize,
                    r1: r1 as usize,
                });
            }
        }
        scratch.own.blobs = out.len();
    }

    fn identify(
        &self,
        _input: &Input<'_>,
        _scratch: &mut Scratch<DiscScratch>,
        b: &Blob,
    ) -> Option<Identified<Blob>> {
        // Round enough: the box nearly square.
        let (w, h) = ((b.c1 - b.c0) as f64, (b.r1 - b.r0) as f64);
        (w.min(h) / w.max(h) > 0.8).then_some(Identified {
            candidate: *b,
            score: w * h,
        })
    }

    fn keypoints(
        &self,
        input: &Input<'_>,
        _camera: &Camera,
        id: &Identified<Blob>,
        scratch: &mut Scratch<DiscScratch>,
        out: &mut Vec<Correspondence>,
    ) -> bool {
        let frame = &input.gray;
        // Moments of linear light over the box and a margin: the centre, and the radius from
        // the second moment (a uniform disc's mean squared distance from its centre is r²/2,
        // whatever its brightness; a blur of σ adds only 2σ²).
        let b = id.candidate;
        let linear = linear_light_table(2.2);
        let dark = linear[usize::from(scratch.own.level / 2)];
        let (c0, r0) = (b.c0.saturating_sub(2), b.r0.saturating_sub(2));
        let (c1, r1) = (
            (b.c1 + 2).min(frame.width() - 1),
            (b.r1 + 2).min(frame.height() - 1),
        );
        let weights = || {
            (r0..=r1).flat_map(move |r| {
                (c0..=c1).map(move |c| {
                    let w = (linear[usize::from(frame.at(c, r))] - dark).max(0.0);
                    (Vector2::new(c as f64, r as f64), w)
                })
            })
        };
        let s: f64 = weights().map(|(_, w)| w).sum();
        if s <= 0.0 {
            return false;
        }
        let centre = weights().map(|(p, w)| w * p).sum::<Vector2<f64>>() / s;
        let second = weights()
            .map(|(p, w)| w * (p - centre).norm_squared())
            .sum::<f64>()
            / s;
        let radius = (2.0 * second).sqrt();
        let offsets = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)];
        for (m, (du, dv)) in self.keypoints_m.iter().zip(offsets) {
            out.push(Correspondence {
                marker_m: *m,
                image_px: centre + radius * Vector2::new(du, dv),
            });
        }
        true
    }

    fn notes(&self, scratch: &Scratch<DiscScratch>, out: &mut Notes) {
        out.set("blobs", NoteValue::Number(scratch.own.blobs as f64));
        out.set_text("colour", scratch.own.colour);
    }
}

#[test]
fn a_family_from_outside_the_crate_runs_through_the_detector_and_the_tracker() {
    let camera = Camera::from_hfov(320, 240, 70.0).expect("camera");
    let family = plug(Disc::new(1.0, Reads::Gray));
    let scene = Scene::with_marker(family.as_ref(), 512, Ground::Concrete, 1);
    let renderer = Renderer::new(camera.clone(), 2);
    let mut detector = Detector::new(family, camera, DetectorParams::default()).expect("detector");
    let mut tracker = PoseTracker::new(TrackParams::default());
    let mut worst_pct = 0.0f64;
    for i in 0..20 {
        // Straight down, no yaw, drifting sideways while descending from 4 m to 2.1 m.
        let (x, y, z) = (0.2 - 0.02 * i as f64, 0.1, 4.0 - 0.1 * i as f64);
        let eye = Vector3::new(x, y, z);
        let target = Vector3::new(x, y, 0.0);
        let truth = MarkerToCamera::look_at(&eye, &target, &Vector3::y()).expect("view");
        let img = renderer.render(&scene, &truth, &SensorParams::default(), i);
        let r = detector.detect(&img.view()).expect("frame");
        assert!(r.candidates >= 1 && r.identified >= 1, "frame {i}: {r:?}");
        assert_eq!(
            r.notes.get("blobs"),
            Some(NoteValue::Number(r.candidates as f64))
        );
        let d = r
            .detection
            .unwrap_or_else(|| panic!("frame {i}: no detection"));
        let err = (d.estimate.marker_to_camera.translation - truth.translation).norm();
        worst_pct = worst_pct.max(100.0 * err / truth.translation.norm());
        let meas = (d.estimate.marker_to_camera, d.estimate.covariance);
        let est = tracker
            .step(i as f64 / 10.0, Some((&meas.0, meas.1.as_ref())))
            .expect("tracked");
        assert!(est.valid, "frame {i}: track not valid");
        let track_err = (est.marker_to_camera.translation - truth.translation).norm();
        assert!(
            track_err < 0.05 * z,
            "frame {i}: track {track_err:.3} m off"
        );
    }
    assert!(
        worst_pct < 1.0,
        "worst position error {worst_pct:.2}% of range"
    );
}

/// The descent's view `i`: straight down, no yaw.
fn view(i: usize) -> MarkerToCamera {
    let (x, y, z) = (0.2 - 0.02 * i as f64, 0.1, 4.0 - 0.1 * i as f64);
    MarkerToCamera::look_at(
        &Vector3::new(x, y, z),
        &Vector3::new(x, y, 0.0),
        &Vector3::y(),
    )
    .expect("view")
}

#[test]
fn a_family_that_reads_colour_gets_the_frame_as_it_came_and_refuses_a_gray_one() {
    let camera = Camera::from_hfov(320, 240, 70.0).expect("camera");
    let scene = Scene::with_marker(
        plug(Disc::new(1.0, Reads::Gray)).as_ref(),
        512,
        Ground::Concrete,
        2,
    );
    let renderer = Renderer::new(camera.clone(), 2);
    let render = |i: usize, mode| {
        renderer.render_exposure(
            &scene,
            &[view(i)],
            &SensorParams::default(),
            i as u64,
            &FrameExtras::default(),
            mode,
        )
    };
    let mut both = Detector::new(
        plug(Disc::new(1.0, Reads::GrayAndColour)),
        camera.clone(),
        DetectorParams::default(),
    )
    .expect("detector");
    for i in [0, 7, 14] {
        let truth = view(i);
        let RenderedImage::Rgb(rgb) = render(i, ColorMode::Rgb) else {
            panic!("an RGB frame")
        };
        let RenderedImage::Gray(mosaic) = render(i, ColorMode::Bayer) else {
            panic!("a mosaic")
        };
        for (frame, kind) in [
            (FrameView::Rgb(rgb.view()), "rgb"),
            (FrameView::Bayer(mosaic.view(), BayerPattern::Rggb), "bayer"),
        ] {
            let r = both.detect_frame(&frame).expect("frame");
            assert_eq!(r.notes.text("colour"), Some(kind));
            assert!(r.timings.preprocess_ms > 0.0, "the gray view was made");
            let d = r
                .detection
                .unwrap_or_else(|| panic!("{kind} frame {i}: no detection"));
            let err = (d.estimate.marker_to_camera.translation - truth.translation).norm();
            assert!(
                err < 0.01 * truth.translation.norm(),
                "{kind} frame {i}: {err} m"
            );
        }
        // A gray family gets no colour.
        let mut gray_only = Detector::new(
            plug(Disc::new(1.0, Reads::Gray)),
            camera.clone(),
            DetectorParams::default(),
        )
        .expect("detector");
        let r = gray_only.detect_rgb(&rgb.view()).expect("frame");
        assert_eq!(r.notes.text("colour"), None);
        assert!(r.detection.is_some());
    }
    // A gray frame for a family that reads colour: a clear error, not a silent miss.
    let mut colour_only = Detector::new(
        plug(Disc::new(1.0, Reads::Colour)),
        camera,
        DetectorParams::default(),
    )
    .expect("detector");
    let RenderedImage::Gray(gray) = render(0, ColorMode::Gray) else {
        panic!("a gray frame")
    };
    let e = colour_only.detect(&gray.view()).unwrap_err();
    assert_eq!(e, DetectError::NeedsColour { family: "disc" });
    assert!(e.to_string().contains("reads colour"), "{e}");
}
