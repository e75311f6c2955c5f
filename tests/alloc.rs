//! The detector's hot path allocates nothing once its buffers have grown: a frame, searched
//! whole or near the last pose, costs no heap allocation. Its own test binary, because it counts
//! the allocations of the thread it runs on through a global allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use touchdown::detector::{Detector, DetectorParams};
use touchdown::image::{BayerPattern, FrameView, GrayImage, RgbImage};
use touchdown::markers::{Family, FamilyOptions, LightMode};
use touchdown::sim::{CameraPreset, Renderer, Scenario, ScenarioName};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: every call is forwarded to the system allocator unchanged; the counter is a
// thread-local `Cell` with a const initialiser, which never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|a| a.get())
}

/// Frames of a landing (10 m down to 1.2 m) by day and by night and of hover-moving, rendered
/// once.
fn frames(family: Family) -> Vec<GrayImage> {
    let camera = CameraPreset::Global640.camera().unwrap();
    let marker = family.build(1.0).unwrap();
    let renderer = Renderer::new(camera.clone(), 2);
    let mut out = Vec::new();
    for name in [
        ScenarioName::LandingDay,
        ScenarioName::HoverMoving,
        ScenarioName::Night,
    ] {
        let scenario = Scenario::new(name, camera.clone(), 12, 15.0, 3).unwrap();
        let scene = scenario.scene(marker.as_ref(), 1024);
        for i in 0..scenario.poses.len() {
            out.push(scenario.render_frame(i, &renderer, &scene).0);
        }
    }
    out
}

#[test]
fn a_warm_detector_allocates_nothing_per_frame() {
    let night = FamilyOptions {
        light: LightMode::Night,
        ..FamilyOptions::default()
    };
    // Sectors by day and by paper 001's night path, whatever the clock says.
    let day = FamilyOptions {
        light: LightMode::Day,
        ..FamilyOptions::default()
    };
    for (family, options) in [
        (Family::Square, FamilyOptions::default()),
        (Family::Concentric, FamilyOptions::default()),
        (Family::Helipad, FamilyOptions::default()),
        (Family::Sectors, day),
        (Family::Sectors, night),
    ] {
        let frames = frames(family);
        // The same frames in colour (each gray value on all three channels) and as mosaics.
        let rgb: Vec<RgbImage> = frames
            .iter()
            .map(|f| RgbImage::from_fn(f.width(), f.height(), |c, r| [f.get(c, r).unwrap(); 3]))
            .collect();
        let camera = CameraPreset::Global640.camera().unwrap();
        let mut detector = Detector::new(
            family.build_with(1.0, &options).unwrap(),
            camera,
            DetectorParams::default(),
        )
        .unwrap();
        // Two rounds: the first grows the buffers, the second must not allocate. Each frame is
        // searched whole, then near the pose it gave (the path of `--track`).
        let mut found = 0;
        let mut counted = Vec::new();
        for round in 0..2 {
            for (i, frame) in frames.iter().enumerate() {
                let before = allocations();
                let whole = detector.detect(&frame.view()).unwrap();
                let pose = whole.detection.map(|d| d.estimate.marker_to_camera);
                let near = detector.detect_near(&frame.view(), pose.as_ref()).unwrap();
                // Colour and mosaic frames: their gray view made in the detector's buffers.
                for view in [
                    FrameView::Rgb(rgb[i].view()),
                    FrameView::Bayer(frame.view(), BayerPattern::Grbg),
                ] {
                    detector.detect_near_frame(&view, pose.as_ref()).unwrap();
                }
                let spent = allocations() - before;
                if round == 1 {
                    found += near.detection.is_some() as usize;
                    if spent > 0 {
                        counted.push((i, spent));
                    }
                }
            }
        }
        assert!(
            found >= frames.len() / 2,
            "{} {:?}: found in {found} of {} frames",
            family.name(),
            options.light,
            frames.len()
        );
        assert!(
            counted.is_empty(),
            "{} {:?}: allocations (frame, count) on the second round: {counted:?}",
            family.name(),
            options.light
        );
    }
}
