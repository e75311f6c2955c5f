//! Rendered flights of a point pattern (`balls`, `dots`) or a printed marker (`sectors`)
//! scored as the issues count them: recall over the frames a rule counts, false patterns, the
//! pose's errors.

#![allow(dead_code)]

use touchdown::detector::{Detector, DetectorParams};
use touchdown::geometry::Camera;
use touchdown::markers::Family;
use touchdown::sim::photo::{GroundLibrary, GroundPhoto};
use touchdown::sim::{ColorMode, PointPattern, Renderer, Scenario, ScenarioName};

/// What a flight found.
pub struct Score {
    /// Frames the flight's rule counts (the whole pattern in view, in the family's range).
    pub in_range: usize,
    /// Of those, found.
    pub found: usize,
    /// Detections more than diag/8 from the true centre, or with no pattern.
    pub false_positives: usize,
    /// Per counted detection, the position's error, % of the range.
    pub position_pct: Vec<f64>,
    /// Per counted detection, the rotation's error, degrees.
    pub rotation_deg: Vec<f64>,
    /// Per counted detection with a covariance, the position's error squared in units of the
    /// stated covariance (eᵀΣₜ⁻¹e, χ² with 3 degrees of freedom when the covariance is honest:
    /// median 2.37).
    pub position_nees: Vec<f64>,
    /// Per counted detection, the centre's error, pixels (the centre location error).
    pub centre_px: Vec<f64>,
    /// Per counted detection, the direction's error, degrees.
    pub direction_deg: Vec<f64>,
}

impl Score {
    /// Found over counted.
    pub fn recall(&self) -> f64 {
        self.found as f64 / self.in_range as f64
    }

    /// One line for the test's log: found, false, the medians.
    pub fn summary(&self) -> String {
        format!(
            "{}/{} in range found, {} false, position {:.2}% of range, rotation {:.2}°, \
             position NEES {:.2} (medians)",
            self.found,
            self.in_range,
            self.false_positives,
            median(&self.position_pct),
            median(&self.rotation_deg),
            median(&self.position_nees)
        )
    }
}

/// The median of `v` (NaN when empty).
pub fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// A flight of a family over its pattern or its print.
pub struct Flight<'a> {
    pub family: Family,
    /// The point pattern rendered (`None`: the family's print).
    pub pattern: Option<PointPattern>,
    pub side_m: f64,
    pub camera: Camera,
    pub scenario: ScenarioName,
    pub frames: usize,
    /// Whether the pattern is on the ground.
    pub marker: bool,
    pub seed: u64,
    pub mode: ColorMode,
    /// A photographed ground from `data/ground`, instead of the scenario's own.
    pub photo: Option<&'a str>,
    /// Whether a frame showing the whole pattern counts for recall, from its range, metres.
    pub counted: &'a dyn Fn(f64) -> bool,
    /// A white balance off neutral: the camera's gains on R, G and B (linear light) relative to
    /// a neutral one, applied to RGB frames (`None`: neutral).
    pub cast: Option<[f64; 3]>,
}

/// `image` (sRGB) as a camera whose white balance multiplies R, G and B by `gains` (linear).
pub fn with_cast(image: &mut touchdown::image::RgbImage, gains: [f64; 3]) {
    let lut: Vec<[u8; 3]> = (0..256)
        .map(|v| {
            let lin = (v as f64 / 255.0).powf(2.2);
            gains.map(|g| (255.0 * (lin * g).min(1.0).powf(1.0 / 2.2)).round() as u8)
        })
        .collect();
    for y in 0..image.height() {
        for px in image.row_mut(y) {
            *px = [0, 1, 2].map(|c| lut[usize::from(px[c])][c]);
        }
    }
}

/// Flies `f`, untracked.
pub fn fly(f: &Flight) -> Score {
    fly_with(f, &touchdown::markers::FamilyOptions::default())
}

/// Flies `f`, untracked, its family built with `options`.
pub fn fly_with(f: &Flight, options: &touchdown::markers::FamilyOptions) -> Score {
    let family = f.family.build_with(f.side_m, options).unwrap();
    let camera = f.camera.clone();
    let mut scenario = Scenario::new(f.scenario, camera.clone(), f.frames, 15.0, f.seed).unwrap();
    scenario.marker_present &= f.marker;
    let scene = scenario.scene(family.as_ref(), 64);
    let mut scene = match f.pattern {
        Some(p) => scenario.with_points(scene, p, f.side_m),
        None => scene,
    };
    if let Some(name) = f.photo {
        let library = GroundLibrary::locate(None).expect("data/ground");
        let image = library.load(name).expect("a ground photo");
        scene.ground_photo = Some(GroundPhoto::new(&image, 0.005));
    }
    let renderer = Renderer::new(camera.clone(), 2);
    let mut det = Detector::new(family, camera, DetectorParams::default()).unwrap();
    let mut s = Score {
        in_range: 0,
        found: 0,
        false_positives: 0,
        position_pct: vec![],
        rotation_deg: vec![],
        position_nees: vec![],
        centre_px: vec![],
        direction_deg: vec![],
    };
    for i in 0..f.frames {
        let (mut img, truth) = scenario.render_frame_as(i, &renderer, &scene, f.mode);
        if let (Some(gains), touchdown::sim::RenderedImage::Rgb(rgb)) = (f.cast, &mut img) {
            with_cast(rgb, gains);
        }
        let r = det.detect_frame(&img.view_as(f.mode)).unwrap();
        let t = &scenario.poses[i];
        let range = t.translation.norm();
        let counted =
            scenario.marker_present && truth.visible_fraction >= 1.0 && (f.counted)(range);
        s.in_range += usize::from(counted);
        let Some(d) = r.detection else { continue };
        let near = truth
            .center_px
            .is_some_and(|c| (c - d.center_px).norm() <= truth.marker_diag_px / 8.0);
        if !(scenario.marker_present && near) {
            s.false_positives += 1;
            continue;
        }
        if counted {
            s.found += 1;
            let m = &d.estimate.marker_to_camera;
            s.position_pct
                .push(100.0 * (m.translation - t.translation).norm() / range);
            s.rotation_deg.push(m.rotation_error(t).to_degrees());
            if let (Some(c), Some(dir)) = (truth.center_px, truth.direction_deg) {
                s.centre_px.push((c - d.center_px).norm());
                s.direction_deg
                    .push(((d.direction_deg - dir + 180.0).rem_euclid(360.0) - 180.0).abs());
            }
            if let Some(c) = d.estimate.covariance {
                let e = m.translation - t.translation;
                let sigma_t: nalgebra::Matrix3<f64> = c.fixed_view::<3, 3>(0, 0).into_owned();
                if let Some(inv) = sigma_t.try_inverse() {
                    s.position_nees.push((e.transpose() * inv * e)[0]);
                }
            }
        }
    }
    s
}
