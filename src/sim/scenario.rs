//! Built-in scenarios: trajectories, cameras, ground and light, deterministic by seed.
//!
//! Trajectories put the camera above the marker (marker frame, metres) looking down, with the
//! image top toward the marker's +y at zero yaw, then add drift, yaw changes and small tilts.

use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use std::sync::Arc;

use super::clutter::{clutter_objects, clutter_prints, place_prints};
use super::photo::{GroundError, GroundLibrary, GroundPhoto};
use super::{
    frame_truth_with, ColorMode, Decal, FrameExtras, FrameTruth, Ground, MipMap, Occluder,
    PointPattern, RenderedImage, Renderer, Scene, SensorParams, Sun,
};
use crate::geometry::{rotation_from_rpy, Camera, CameraError, Distortion, MarkerToCamera};
use crate::image::GrayImage;
use crate::markers::render_print;
use crate::markers::AnyFamily;
use std::path::Path;

/// Errors in scenario settings.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SimError {
    /// A setting is out of range.
    #[error("sim setting {name} is {value}, it must be {must}")]
    Invalid {
        /// Setting.
        name: &'static str,
        /// Value.
        value: f64,
        /// Allowed range.
        must: &'static str,
    },
    /// The camera preset is invalid.
    #[error(transparent)]
    Camera(#[from] CameraError),
    /// The photographed ground could not be read.
    #[error(transparent)]
    Ground(#[from] GroundError),
}

/// Most frames a scenario flies: its poses (and a blurred frame's sub-exposure poses) are
/// computed up front, so a flight of 10¹² frames is refused instead of taking the memory
/// (about 2 h at 15 fps).
pub const MAX_FRAMES: usize = 100_000;

/// The built-in scenarios.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum ScenarioName {
    /// Daylight descent from 10 m to 1.2 m with lateral drift, yaw changes and small tilts.
    LandingDay,
    /// The same descent at dusk: a tenth of the light, longer exposure, more noise.
    Dusk,
    /// Approach with the camera tilted 20°–50° from the vertical, from 9 m down to 3 m range.
    Oblique,
    /// The landing descent over ground with no marker, for false positives.
    Empty,
    /// Hovering at about 2.5 m while the marker is slid and spun on the ground under the
    /// vehicle (paper 001's sub-database 2).
    HoverMoving,
    /// A slow descent from 6 m to 2 m while a 1.8 m board carried 0.4 m above the ground crosses
    /// the marker at 1.25 m/s, its shadow (sun about 50° from the zenith) ahead of it: the
    /// marker is partly or wholly covered for about 2 s (30 frames at 15 fps).
    Occlusion,
    /// The landing descent at night, about 5 lx (paper 003): 1/200 of daylight, the exposure
    /// raised 20×, so a white print collects 900 electrons and the read noise shows; the light
    /// falls off from a lamp to the right (1.5× the centre's at the right edge, 0.5× at the left).
    Night,
    /// The landing descent over ground strewn with look-alikes (paper 001's toy markers): a
    /// half copy and a 0.4-scale copy of the marker, a ring, a disc, a block "H" and a checker
    /// print, 1.2 to 2.7 m from the marker.
    Clutter,
    /// Paper 000's landing: down from 4 m to 1.5 m in the first sixth of the flight, a hover at
    /// 1.5 m held within a few centimetres for the next two thirds (at least 10 s when the
    /// flight lasts 15 s or more), then the descent to 0.2 m.
    HoverLand,
    /// A swaying descent from 8 m to 1.5 m (up to 2 m/s sideways, 1.2 rad/s of yaw) filmed with
    /// a 20 ms exposure: motion blur from integrating 7 sub-frames over the shutter time.
    Blur,
    /// Free flight over the landing site: 2.5 to 10.5 m up, up to 4 m and 3 m to the sides (the
    /// marker leaves the view and comes back), a full turn of yaw every 20 s, up to 15° of
    /// roll and pitch.
    FreeFlight,
    /// The last metres with a fixed-focus lens focused at 5 m (2 mm aperture, a 4 mm f/2 board
    /// lens): down from 5 m to 0.3 m, the blur disc growing to about 2.6 px on global640.
    Defocus,
    /// The whole landing by day, 10 m down to 0.3 m: the landing-day flight (drift, yaw
    /// changes, small tilts) carried on to touchdown, the altitude falling geometrically (as
    /// much time from 10 m to 1.7 m as from 1.7 m to 0.3 m) and the drift with it.
    Touchdown,
    /// The whole landing, 10 m down to 0.5 m (as `touchdown`), over photographed ground (a
    /// patchwork of paving, stone, grass and wood from `data/ground`) strewn with clutter:
    /// posters of nested circles and ellipses, a chessboard, polka dots, printed text, a
    /// dark phone, photo prints, coins, bottle caps and balls. 1280×720 by default.
    ClutterReal,
    /// The occlusion descent (6 m to 2 m) over the real clutter: a dark bag carried 0.5 m up
    /// and a person-sized board 1.4 m up cross the marker one after the other, their shadows
    /// (sun about 40° from the zenith) moving ahead of them. 1280×720 by default.
    OcclusionReal,
    /// Paper 003's night: about 5 lx through the 140° fisheye (1280×1024) with strong read
    /// noise, over dark real ground; an approach at 12 m from 7 m away, a hover at 12 m, then
    /// the descent to 1 m.
    NightFisheye,
    /// Fast lateral passes at 6 m over the real clutter, up to 7.6 m/s filmed with a 20 ms
    /// exposure (11 sub-frames): up to about 15 px of motion blur on a marker 140 px across.
    /// 1280×720 by default.
    BlurFast,
    /// The marker seen from 12 m to 9 m away, 30° to 50° from the nadir and back, over the
    /// real clutter: about 60 px across. 1280×720 by default.
    ObliqueFar,
    /// A hover at 10 m over real ground while the marker is slid and spun under the vehicle
    /// (as `hover-moving`, from four times as high). 1280×720 by default.
    HoverReal,
    /// Paper 001's sub-database 2 at 10 m (its Figure 15 b, d, f): a hover at 10 m over real
    /// ground while the marker is kicked across it, a kick every 3 s sliding it up to 1.5 m
    /// (up to about 3.7 m/s) and spinning it by half a turn to a turn and a half, with two
    /// toy copies of the marker (torn in half, and at 0.4 scale) lying 2.4 to 2.8 m from
    /// where it starts. 1280×720 by default.
    HoverKicked,
    /// Paper 004's tethered quadcopter over its sheet: up and down between about 1 m and 3 m
    /// (a 90 s cycle, starting low), a few centimetres of sway, a slow heading wander, roll
    /// and pitch under 1.5°. The autopilot's yaw comes from a gyro that drifts, 1°/min of bias
    /// plus a random walk of 0.03°/√s ([`Scenario::gyro_yaw_drift`], added to the yaw
    /// `touchdown sim` writes to attitude.csv). The paper's 8 MP camera by default.
    TetheredHover,
}

impl ScenarioName {
    /// Whether the scenario's ground is photographed (the photos from a [`GroundLibrary`]).
    pub fn real_ground(&self) -> bool {
        matches!(
            self,
            ScenarioName::ClutterReal
                | ScenarioName::OcclusionReal
                | ScenarioName::NightFisheye
                | ScenarioName::BlurFast
                | ScenarioName::ObliqueFar
                | ScenarioName::HoverReal
                | ScenarioName::HoverKicked
        )
    }

    /// The camera the scenario is made for, when none is named.
    pub fn camera_preset(&self) -> CameraPreset {
        match self {
            ScenarioName::NightFisheye => CameraPreset::Fisheye1280,
            ScenarioName::TetheredHover => CameraPreset::Picam8mp,
            s if s.real_ground() => CameraPreset::Phantom720,
            _ => CameraPreset::Global640,
        }
    }

    /// The scenario's name on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            ScenarioName::LandingDay => "landing-day",
            ScenarioName::Dusk => "dusk",
            ScenarioName::Oblique => "oblique",
            ScenarioName::Empty => "empty",
            ScenarioName::HoverMoving => "hover-moving",
            ScenarioName::Occlusion => "occlusion",
            ScenarioName::Night => "night",
            ScenarioName::Blur => "blur",
            ScenarioName::Clutter => "clutter",
            ScenarioName::HoverLand => "hover-land",
            ScenarioName::FreeFlight => "free-flight",
            ScenarioName::Defocus => "defocus",
            ScenarioName::Touchdown => "touchdown",
            ScenarioName::ClutterReal => "clutter-real",
            ScenarioName::OcclusionReal => "occlusion-real",
            ScenarioName::NightFisheye => "night-fisheye",
            ScenarioName::BlurFast => "blur-fast",
            ScenarioName::ObliqueFar => "oblique-far",
            ScenarioName::HoverReal => "hover-real",
            ScenarioName::HoverKicked => "hover-kicked",
            ScenarioName::TetheredHover => "tethered-hover",
        }
    }
}

/// Camera presets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum CameraPreset {
    /// 640×480, 75° horizontal, mild barrel distortion: a global-shutter board camera as in paper 000.
    Global640,
    /// 1280×720, 94° horizontal, like the DJI Phantom 4 of paper 001.
    Phantom720,
    /// 1280×1024, 140° equidistant fisheye, as in paper 003.
    Fisheye1280,
    /// 640×480, 48° across the diagonal (39.2° horizontal): paper 002's PointGrey FireFly
    /// colour camera for the table-tennis balls (a ball 3 px in radius at 6 m).
    Firefly640,
    /// 3280×2464, 62.2° × 48.8°: paper 004's Raspberry Pi camera v2.1 (IMX219, 8 MP) for the
    /// coloured dots.
    Picam8mp,
}

impl CameraPreset {
    /// The camera of the preset.
    pub fn camera(&self) -> Result<Camera, CameraError> {
        match self {
            CameraPreset::Global640 => {
                Camera::from_hfov(640, 480, 75.0)?.with_distortion(Distortion::PlumbBob {
                    k1: -0.08,
                    k2: 0.012,
                    p1: 0.0004,
                    p2: -0.0003,
                    k3: 0.0,
                })
            }
            CameraPreset::Phantom720 => Camera::from_hfov(1280, 720, 94.0),
            // tan(39.2°/2) = tan(24°)·640/800.
            CameraPreset::Firefly640 => Camera::from_hfov(
                640,
                480,
                2.0 * (24f64.to_radians().tan() * 0.8).atan().to_degrees(),
            ),
            CameraPreset::Picam8mp => Camera::from_hfov(3280, 2464, 62.2),
            CameraPreset::Fisheye1280 => Camera::from_hfov_with_lens(
                1280,
                1024,
                140.0,
                Distortion::Equidistant {
                    k1: -0.02,
                    k2: 0.003,
                    k3: -0.0004,
                    k4: 0.00002,
                },
            ),
        }
    }
}

/// A scenario ready to render: poses at a constant rate, scene and sensor settings.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Which built-in it is.
    pub name: ScenarioName,
    /// The camera.
    pub camera: Camera,
    /// Frame rate, frames per second.
    pub fps: f64,
    /// One pose per frame.
    pub poses: Vec<MarkerToCamera>,
    /// Whether the marker is in the scene.
    pub marker_present: bool,
    /// Ground material.
    pub ground: Ground,
    /// Light and sensor.
    pub sensor: SensorParams,
    /// Seed for ground and noise.
    pub seed: u64,
    /// Per frame: the marker's placement on the ground and the occluders (empty when the
    /// scenario has neither).
    pub extras: Vec<FrameExtras>,
    /// Per frame: the poses during the exposure, for motion blur (empty: no blur).
    pub exposure_poses: Vec<Vec<MarkerToCamera>>,
    /// The photographed ground of a real-ground scenario.
    pub ground_photo: Option<GroundPhoto>,
    /// A real-ground scenario's prints (texture, side in metres), placed around the marker by
    /// [`Self::scene`].
    pub prints: Vec<(Arc<MipMap>, f64)>,
    /// Per frame: how far the autopilot's gyro yaw has drifted from the truth, radians (empty:
    /// the autopilot's yaw is the truth). `tethered-hover` has one.
    pub gyro_yaw_drift: Vec<f64>,
}

/// `tethered-hover`'s gyro: yaw bias, degrees per second (1°/min).
pub const GYRO_YAW_BIAS_DEG_PER_S: f64 = 1.0 / 60.0;
/// `tethered-hover`'s gyro: yaw random walk, degrees per √second.
pub const GYRO_YAW_WALK_DEG_PER_SQRT_S: f64 = 0.03;

/// A gyro's yaw drift at each of `frames` frames `1/fps` apart: `bias` (rad/s) times the time
/// plus a random walk of `walk` rad/√s, starting at zero.
fn gyro_drift(frames: usize, fps: f64, bias: f64, walk: f64, seed: u64) -> Vec<f64> {
    let mut rng = crate::random::SplitMix64::new(seed ^ 0x6E0D);
    let dt = 1.0 / fps;
    let mut wander = 0.0;
    (0..frames)
        .map(|i| {
            if i > 0 {
                wander += walk * dt.sqrt() * rng.gaussian();
            }
            bias * i as f64 * dt + wander
        })
        .collect()
}

/// The real-ground scenarios' day ground: photos and their scales (metres per pixel).
const DAY_GROUND: [(&str, f64); 12] = [
    ("gimp_stone33.png", 0.006),
    ("gimp_rock.png", 0.005),
    ("gimp_brick.png", 0.004),
    ("gimp_ground1.png", 0.01),
    ("gimp_terra.png", 0.005),
    ("gimp_cracked.png", 0.006),
    ("mate_greenmeadow.jpg", 0.004),
    ("mate_wood.jpg", 0.003),
    ("gimp_slate.png", 0.006),
    ("gimp_leaves.png", 0.006),
    ("gimp_granite1.png", 0.005),
    ("mate_raindrops.jpg", 0.004),
];

/// The night ground: dark stone and tarmac-like surfaces.
const NIGHT_GROUND: [(&str, f64); 6] = [
    ("gimp_granite1.png", 0.005),
    ("gimp_slate.png", 0.006),
    ("gimp_stone33.png", 0.006),
    ("gimp_rock.png", 0.005),
    ("gimp_ground1.png", 0.01),
    ("gimp_cracked.png", 0.006),
];

/// Photographs printed as posters among the clutter, with their sides in metres.
const PHOTO_PRINTS: [(&str, f64); 3] = [
    ("mate_twowings.jpg", 0.84),
    ("mate_blinds.jpg", 0.6),
    ("mate_garden.jpg", 0.6),
];

/// Sides of [`clutter_prints`]' prints, metres, in its order.
const PRINT_SIDES_M: [f64; 9] = [0.7, 0.8, 0.9, 0.6, 0.6, 0.7, 0.6, 0.8, 0.5];

/// Where the real-ground clutter lies: from and to this far from the marker's centre, metres.
const CLUTTER_REACH_M: (f64, f64) = (1.2, 7.0);

/// Camera orientation looking down from `position`, yawed by `yaw` about the vertical and tilted
/// by `roll`, `pitch` about the camera's own x and y axes.
fn downward_pose(position: Vector3<f64>, yaw: f64, roll: f64, pitch: f64) -> MarkerToCamera {
    // Level, looking down, image top toward +y: x_c = +x, y_c = −y, z_c = −z.
    let down = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
        1.0, 0.0, 0.0, //
        0.0, -1.0, 0.0, //
        0.0, 0.0, -1.0,
    ));
    let marker_from_camera = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
        * down
        * rotation_from_rpy(roll, pitch, 0.0);
    let rotation = marker_from_camera.inverse();
    MarkerToCamera {
        rotation,
        translation: -(rotation * position),
    }
}

/// Paper 001's toy markers, as printed textures: `family`'s marker torn in half (its right half
/// bare paper) and a whole copy (laid at a smaller scale).
fn toy_prints(family: &dyn AnyFamily, px: usize) -> [Arc<MipMap>; 2] {
    let full = family.texture(px);
    let half = GrayImage::from_fn(px, px, |c, r| {
        if c < px / 2 {
            full.view().at(c, r)
        } else {
            255
        }
    });
    [
        Arc::new(MipMap::from_print(&half)),
        Arc::new(MipMap::from_print(&full)),
    ]
}

/// `hover-kicked`'s two toy copies of `family`'s marker on the ground, 2.4 and 2.8 marker
/// sides from where the marker starts (clear of its path, which keeps within 1.2 sides plus
/// its own half side): the copy torn in half and a 0.4-scale copy.
pub fn toy_decals(family: &dyn AnyFamily, px: usize) -> Vec<Decal> {
    let [half, copy] = toy_prints(family, px.clamp(16, 1024));
    let side = family.side_m();
    decals_at(
        [
            (half, (2.0, -1.6), side, 2.1),
            (copy, (-2.1, 1.4), 0.4 * side, 0.7),
        ],
        side,
    )
}

/// Decals of (texture, centre in marker sides, side in metres, angle in radians).
fn decals_at(
    prints: impl IntoIterator<Item = (Arc<MipMap>, (f64, f64), f64, f64)>,
    marker_side_m: f64,
) -> Vec<Decal> {
    prints
        .into_iter()
        .map(|(texture, (x, y), side_m, angle_rad)| Decal {
            texture,
            center_m: (x * marker_side_m, y * marker_side_m),
            side_m,
            angle_rad,
        })
        .collect()
}

/// The `clutter` scenario's prints: look-alikes of `family`'s marker and other shapes.
pub fn clutter_decals(family: &dyn AnyFamily, px: usize) -> Vec<Decal> {
    let px = px.clamp(16, 1024);
    let [half, copy] = toy_prints(family, px);
    let radius = |x: f64, y: f64| (x * x + y * y).sqrt();
    let ring = render_print(px, 1.0, |x, y| !(0.3..=0.42).contains(&radius(x, y)));
    let disc = render_print(px, 1.0, |x, y| radius(x, y) > 0.35);
    let letter_h = render_print(px, 1.0, |x, y| {
        let post = (0.2..=0.32).contains(&x.abs()) && y.abs() <= 0.4;
        let bar = x.abs() <= 0.32 && y.abs() <= 0.06;
        !(post || bar)
    });
    let checker = render_print(px, 1.0, |x, y| {
        let inside = x.abs() <= 0.4 && y.abs() <= 0.4;
        !(inside && ((4.0 * x).floor() as i64 + (4.0 * y).floor() as i64).rem_euclid(2) == 0)
    });
    let side = family.side_m();
    let mut decals = vec![
        (half, (2.2, 0.8), side, 0.5),
        (copy, (-1.8, 1.5), 0.4 * side, 1.1),
    ];
    for (print, at, size, angle) in [
        (ring, (1.2, -2.0), 0.8, 0.0),
        (disc, (-2.3, -1.2), 0.6, 0.0),
        (letter_h, (0.3, 2.6), 0.9, -0.4),
        (checker, (-0.6, -2.6), 0.7, 0.3),
    ] {
        decals.push((Arc::new(MipMap::from_print(&print)), at, size * side, angle));
    }
    decals_at(decals, side)
}

/// Sub-frames integrated over the `blur` scenario's exposure.
const BLUR_SUBFRAMES: usize = 7;
/// Sub-frames integrated over the `blur-fast` scenario's exposure (15 px of blur: about 1.4 px
/// between sub-frames).
const BLUR_FAST_SUBFRAMES: usize = 11;
/// Exposure time of the `blur` and `blur-fast` scenarios, seconds.
const BLUR_EXPOSURE_S: f64 = 0.02;

/// Speed of the `occlusion` scenario's board, m/s.
const OCCLUDER_SPEED_MPS: f64 = 1.25;

/// The camera `range` metres from the marker, `tilt` from its normal toward `azimuth`,
/// looking at it, the image top pointing away from it.
fn looking_at_marker(range: f64, tilt: f64, azimuth: f64) -> MarkerToCamera {
    let pos = Vector3::new(
        range * tilt.sin() * azimuth.cos(),
        range * tilt.sin() * azimuth.sin(),
        range * tilt.cos(),
    );
    let away = Vector3::new(azimuth.cos(), azimuth.sin(), 0.0);
    MarkerToCamera::look_at(&pos, &Vector3::zeros(), &(away + Vector3::z() * 1e-3))
        .unwrap_or_else(|| downward_pose(pos, azimuth, 0.0, 0.0))
}

/// The downward camera at `eye` (ground frame, its yaw `yaw0`) over a marker at (x, y) turned
/// by `spin` on the ground (`placement`), in the marker's frame: Rᵀ(spin)·(eye − marker).
fn over_moving_marker(
    eye: Vector3<f64>,
    (mx, my, spin): (f64, f64, f64),
    yaw0: f64,
    roll: f64,
    pitch: f64,
) -> MarkerToCamera {
    let (sn, cs) = spin.sin_cos();
    let (dx, dy) = (eye.x - mx, eye.y - my);
    let rel = Vector3::new(cs * dx + sn * dy, -sn * dx + cs * dy, eye.z);
    downward_pose(rel, yaw0 - spin, roll, pitch)
}

/// The `hover-kicked` marker's placement on the ground at time t: (x, y, spin). A kick every
/// [`KICK_PERIOD_S`] slides it, slowing as it goes, from one rest to the next (alternately near
/// the centre and 1.2 m out, so up to 1.5 m) within [`KICK_SLIDE_S`], spinning it by 0.5 to
/// 1.5 turns, alternately one way and the other.
fn kicked_marker_placement(t: f64, ph: &[f64; 4]) -> (f64, f64, f64) {
    let rest = |k: i64| {
        let r = if k % 2 == 0 { 0.3 } else { 1.2 };
        let a = ph[1] + 2.2 * k as f64;
        (r * a.cos(), r * a.sin())
    };
    let turn = |k: i64| {
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        sign * std::f64::consts::PI * (2.0 + (ph[2] + 1.7 * k as f64).sin())
    };
    let t = t.max(0.0);
    let k = (t / KICK_PERIOD_S).floor() as i64;
    // Ease out: the kick's speed highest at its start, zero when the marker comes to rest.
    let u = ((t - k as f64 * KICK_PERIOD_S) / KICK_SLIDE_S).min(1.0);
    let e = 1.0 - (1.0 - u) * (1.0 - u);
    let (from, to) = (rest(k), rest(k + 1));
    let spin = ph[3] + (0..k).map(turn).sum::<f64>() + e * turn(k);
    (
        from.0 + e * (to.0 - from.0),
        from.1 + e * (to.1 - from.1),
        spin,
    )
}

/// `hover-kicked`: a kick every this many seconds.
const KICK_PERIOD_S: f64 = 3.0;
/// `hover-kicked`: how long a kicked marker slides before it rests, seconds.
const KICK_SLIDE_S: f64 = 0.8;

/// The `hover-moving` marker's placement on the ground at time t: (x, y, spin).
fn hover_marker_placement(t: f64, ph: &[f64; 4]) -> (f64, f64, f64) {
    (
        0.45 * (0.45 * t + ph[1]).sin(),
        0.35 * (0.6 * t + ph[2]).cos(),
        0.5 * t + 0.4 * (0.8 * t + ph[3]).sin(),
    )
}

impl Scenario {
    /// Builds a built-in scenario with `frames` frames at `fps` on `camera`; a real-ground
    /// scenario reads its photos from the default [`GroundLibrary`].
    pub fn new(
        name: ScenarioName,
        camera: Camera,
        frames: usize,
        fps: f64,
        seed: u64,
    ) -> Result<Self, SimError> {
        Self::with_ground_dir(name, camera, frames, fps, seed, None)
    }

    /// [`Self::new`] with a real-ground scenario's photos read from `ground_dir` (`None`: the
    /// default [`GroundLibrary`]).
    pub fn with_ground_dir(
        name: ScenarioName,
        camera: Camera,
        frames: usize,
        fps: f64,
        seed: u64,
        ground_dir: Option<&Path>,
    ) -> Result<Self, SimError> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(SimError::Invalid {
                name: "fps",
                value: fps,
                must: "positive",
            });
        }
        if frames == 0 || frames > MAX_FRAMES {
            return Err(SimError::Invalid {
                name: "frames",
                value: frames as f64,
                must: "from 1 to 100000 (a flight's poses are kept in memory)",
            });
        }
        // Per-seed phases so different seeds fly different paths.
        let mut rng = crate::random::SplitMix64::new(seed ^ 0x5EED);
        let ph: [f64; 4] = std::array::from_fn(|_| rng.range(0.0, std::f64::consts::TAU));
        let yaw0 = rng.range(0.0, std::f64::consts::TAU);
        let duration = frames as f64 / fps;
        // The pose at time t (continuous, so that motion blur can sample inside a frame).
        let pose_at = |t: f64| -> MarkerToCamera {
            let s = if frames > 1 {
                (t * fps / (frames - 1) as f64).min(1.0)
            } else {
                0.0
            };
            match name {
                ScenarioName::HoverMoving => {
                    // The vehicle holds 2.5 m with a little drift; the marker slides and
                    // spins under it.
                    let eye = Vector3::new(
                        0.08 * (0.7 * t + ph[0]).sin(),
                        0.08 * (0.5 * t + ph[1]).cos(),
                        2.5 + 0.15 * (0.3 * t + ph[2]).sin(),
                    );
                    let roll = 0.04 * (1.3 * t + ph[3]).sin();
                    let pitch = 0.04 * (1.1 * t + ph[0]).cos();
                    over_moving_marker(eye, hover_marker_placement(t, &ph), yaw0, roll, pitch)
                }
                ScenarioName::TetheredHover => {
                    // 1.05 m to 2.95 m and back every 90 s; the tether keeps the sway small.
                    let alt = 2.0 - 0.95 * (std::f64::consts::TAU * t / 90.0).cos();
                    let pos = Vector3::new(
                        0.03 * (0.4 * t + ph[0]).sin() + 0.01 * (1.7 * t + ph[1]).sin(),
                        0.03 * (0.3 * t + ph[1]).cos() + 0.01 * (1.3 * t + ph[2]).cos(),
                        alt,
                    );
                    let yaw = yaw0 + 0.3 * (0.02 * t + ph[2]).sin() + 0.03 * (0.5 * t).sin();
                    let roll = 0.025 * (0.9 * t + ph[3]).sin();
                    let pitch = 0.025 * (0.7 * t + ph[0]).cos();
                    downward_pose(pos, yaw, roll, pitch)
                }
                ScenarioName::HoverReal | ScenarioName::HoverKicked => {
                    let eye = Vector3::new(
                        0.3 * (0.7 * t + ph[0]).sin(),
                        0.3 * (0.5 * t + ph[1]).cos(),
                        10.0 + 0.4 * (0.3 * t + ph[2]).sin(),
                    );
                    let placement = if name == ScenarioName::HoverKicked {
                        kicked_marker_placement(t, &ph)
                    } else {
                        // The marker slid three times as far as in hover-moving.
                        let (mx, my, spin) = hover_marker_placement(t, &ph);
                        (3.0 * mx, 3.0 * my, spin)
                    };
                    let roll = 0.05 * (1.3 * t + ph[3]).sin();
                    let pitch = 0.05 * (1.1 * t + ph[0]).cos();
                    over_moving_marker(eye, placement, yaw0, roll, pitch)
                }
                ScenarioName::NightFisheye => {
                    // Approach at 12 m from 7 m away over the first 30%, hover to 50%, then
                    // down to 1 m.
                    let ease =
                        |u: f64| 0.5 - 0.5 * (std::f64::consts::PI * u.clamp(0.0, 1.0)).cos();
                    let approach = 1.0 - ease(s / 0.3);
                    let alt = if s < 0.5 {
                        12.0
                    } else {
                        12.0 + (1.0 - 12.0) * ease((s - 0.5) / 0.5)
                    };
                    let drift = 0.03 * alt;
                    let pos = Vector3::new(
                        6.0 * approach * ph[1].cos() + drift * (0.9 * t + ph[0]).sin(),
                        6.0 * approach * ph[1].sin() + drift * (0.6 * t + ph[2]).cos(),
                        alt,
                    );
                    let yaw = yaw0 + 0.5 * (0.2 * t + ph[3]).sin();
                    let roll = 0.05 * (1.3 * t + ph[3]).sin();
                    let pitch = 0.05 * (1.1 * t + ph[0]).cos();
                    downward_pose(pos, yaw, roll, pitch)
                }
                ScenarioName::BlurFast => {
                    // Passes of ±4 m at up to 7.6 m/s along the image's long side, 6 m up.
                    let (along, across) = (4.0 * (1.9 * t + ph[0]).sin(), 0.8 * (0.7 * t).sin());
                    let (sn, cs) = yaw0.sin_cos();
                    let pos = Vector3::new(
                        along * cs - across * sn,
                        along * sn + across * cs,
                        6.0 + 0.3 * (0.4 * t + ph[2]).sin(),
                    );
                    let yaw = yaw0 + 0.15 * (0.5 * t + ph[3]).sin();
                    // The vehicle banks into each pass.
                    let roll = 0.12 * (1.9 * t + ph[0]).cos();
                    let pitch = 0.04 * (0.7 * t + ph[1]).cos();
                    downward_pose(pos, yaw, roll, pitch)
                }
                ScenarioName::ObliqueFar => {
                    let tilt = (30.0
                        + 20.0
                            * (0.5 - 0.5 * (std::f64::consts::TAU * t / duration.max(1e-9)).cos()))
                    .to_radians();
                    let range = 12.0 + (9.0 - 12.0) * s;
                    let azimuth = yaw0 + 0.5 * (0.3 * t + ph[1]).sin();
                    looking_at_marker(range, tilt, azimuth)
                }
                ScenarioName::Occlusion | ScenarioName::OcclusionReal => {
                    let alt = 6.0 + (2.0 - 6.0) * s;
                    let drift = 0.05 * alt;
                    let pos = Vector3::new(
                        drift * (0.9 * t + ph[0]).sin(),
                        drift * (0.6 * t + ph[1]).cos(),
                        alt,
                    );
                    let yaw = yaw0 + 0.3 * (0.35 * t + ph[2]).sin();
                    downward_pose(pos, yaw, 0.0, 0.0)
                }
                ScenarioName::HoverLand => {
                    // Altitude: 4 → 1.5 m over s ∈ [0, 1/6], hold, 1.5 → 0.2 m over [5/6, 1].
                    let alt = if s < 1.0 / 6.0 {
                        4.0 + (1.5 - 4.0) * (6.0 * s)
                    } else if s < 5.0 / 6.0 {
                        1.5
                    } else {
                        1.5 + (0.2 - 1.5) * (6.0 * (s - 5.0 / 6.0))
                    };
                    // The approach starts 0.4 m off and settles within 4 cm.
                    let off = 0.4 * (1.0 - (6.0 * s).min(1.0)) + 0.02;
                    let pos = Vector3::new(
                        off * (0.8 * t + ph[0]).sin(),
                        off * (0.6 * t + ph[1]).cos(),
                        alt,
                    );
                    let yaw = yaw0 + 0.2 * (0.3 * t + ph[2]).sin();
                    downward_pose(pos, yaw, 0.02 * (1.1 * t).sin(), 0.02 * (0.9 * t).cos())
                }
                ScenarioName::Blur => {
                    let alt = 8.0 + (1.5 - 8.0) * s;
                    // Sway of ±0.1·altitude (up to 2 m/s), yaw at up to 1.2 rad/s, roll
                    // and pitch at up to 0.4 rad/s: 2–6 px of blur in 20 ms.
                    let sway = 0.1 * alt;
                    let pos = Vector3::new(
                        sway * (2.5 * t + ph[0]).sin(),
                        0.6 * sway * (2.0 * t + ph[1]).cos(),
                        alt,
                    );
                    let yaw = yaw0 + 0.4 * (3.0 * t + ph[2]).sin();
                    let roll = 0.08 * (5.0 * t + ph[3]).sin();
                    let pitch = 0.06 * (4.0 * t + ph[0]).cos();
                    downward_pose(pos, yaw, roll, pitch)
                }
                ScenarioName::FreeFlight => {
                    let alt = 6.5 + 4.0 * (0.21 * t + ph[0]).sin();
                    let pos = Vector3::new(
                        4.0 * (0.17 * t + ph[1]).sin(),
                        3.0 * (0.23 * t + ph[2]).sin(),
                        alt,
                    );
                    let yaw = yaw0 + std::f64::consts::TAU / 20.0 * t;
                    let roll = 0.26 * (0.5 * t + ph[3]).sin();
                    let pitch = 0.22 * (0.4 * t + ph[0]).cos();
                    downward_pose(pos, yaw, roll, pitch)
                }
                ScenarioName::Defocus => {
                    let alt = 5.0 + (0.3 - 5.0) * s;
                    let drift = 0.05 * alt;
                    let pos = Vector3::new(
                        drift * (0.9 * t + ph[0]).sin(),
                        drift * (0.6 * t + ph[1]).cos(),
                        alt,
                    );
                    let yaw = yaw0 + 0.4 * (0.35 * t + ph[2]).sin();
                    downward_pose(pos, yaw, 0.03 * (1.3 * t).sin(), 0.03 * (1.1 * t).cos())
                }
                ScenarioName::LandingDay
                | ScenarioName::Dusk
                | ScenarioName::Empty
                | ScenarioName::Night
                | ScenarioName::Clutter
                | ScenarioName::Touchdown
                | ScenarioName::ClutterReal => {
                    let alt = if name == ScenarioName::Touchdown {
                        // Geometric: as long from 10 m to 1.7 m as from 1.7 m to 0.3 m.
                        10.0 * (0.3f64 / 10.0).powf(s)
                    } else if name == ScenarioName::ClutterReal {
                        10.0 * (0.5f64 / 10.0).powf(s)
                    } else {
                        10.0 + (1.2 - 10.0) * s
                    };
                    let drift = 0.12 * alt;
                    let pos = Vector3::new(
                        drift * (0.9 * t + ph[0]).sin(),
                        drift * (0.6 * t + ph[1]).cos(),
                        alt,
                    );
                    let yaw = yaw0 + 0.7 * (0.35 * t + ph[2]).sin();
                    let roll = 0.06 * (1.3 * t + ph[3]).sin();
                    let pitch = 0.05 * (1.1 * t + ph[0]).cos();
                    downward_pose(pos, yaw, roll, pitch)
                }
                ScenarioName::Oblique => {
                    let tilt = (20.0
                        + 30.0
                            * (0.5 - 0.5 * (std::f64::consts::PI * t / duration.max(1e-9)).cos()))
                    .to_radians();
                    let range = 9.0 + (3.0 - 9.0) * s;
                    let azimuth = yaw0 + 0.3 * (0.4 * t + ph[1]).sin();
                    looking_at_marker(range, tilt, azimuth)
                }
            }
        };
        let poses: Vec<MarkerToCamera> = (0..frames).map(|i| pose_at(i as f64 / fps)).collect();
        // Motion blur: the poses the shutter sees during the exposure, sampled evenly and
        // centred on the frame's time, so the truth (the pose at that time) is mid-exposure.
        let subframes = match name {
            ScenarioName::Blur => BLUR_SUBFRAMES,
            ScenarioName::BlurFast => BLUR_FAST_SUBFRAMES,
            _ => 0,
        };
        let exposure_poses: Vec<Vec<MarkerToCamera>> = if subframes > 1 {
            (0..frames)
                .map(|i| {
                    let t = i as f64 / fps;
                    (0..subframes)
                        .map(|k| {
                            let f = k as f64 / (subframes - 1) as f64 - 0.5;
                            pose_at(t + BLUR_EXPOSURE_S * f)
                        })
                        .collect()
                })
                .collect()
        } else {
            Vec::new()
        };
        let (ground, sensor) = match name {
            ScenarioName::Dusk => (
                Ground::Asphalt,
                SensorParams {
                    illumination: 0.1,
                    exposure: 4.0,
                    ..SensorParams::default()
                },
            ),
            ScenarioName::Oblique | ScenarioName::FreeFlight | ScenarioName::TetheredHover => {
                (Ground::Concrete, SensorParams::default())
            }
            ScenarioName::ClutterReal
            | ScenarioName::OcclusionReal
            | ScenarioName::BlurFast
            | ScenarioName::ObliqueFar
            | ScenarioName::HoverReal
            | ScenarioName::HoverKicked => (Ground::Concrete, SensorParams::default()),
            ScenarioName::NightFisheye => (
                Ground::Asphalt,
                SensorParams {
                    illumination: 0.005,
                    exposure: 20.0,
                    // A small, hot sensor: twice the read noise.
                    read_noise_e: 12.0,
                    vignetting: 0.45,
                    light_gradient: (0.45, 0.2),
                    ..SensorParams::default()
                },
            ),
            ScenarioName::Defocus => (
                Ground::Grass,
                SensorParams {
                    defocus: Some(super::Defocus {
                        aperture_m: 0.002,
                        focus_m: 5.0,
                    }),
                    ..SensorParams::default()
                },
            ),
            ScenarioName::LandingDay
            | ScenarioName::Empty
            | ScenarioName::Occlusion
            | ScenarioName::Clutter
            | ScenarioName::Touchdown => (Ground::Grass, SensorParams::default()),
            ScenarioName::HoverMoving | ScenarioName::Blur | ScenarioName::HoverLand => {
                (Ground::Gravel, SensorParams::default())
            }
            ScenarioName::Night => (
                Ground::Asphalt,
                SensorParams {
                    illumination: 0.005,
                    exposure: 20.0,
                    vignetting: 0.35,
                    // A street lamp off to the right: 1.5× the light at the right edge, 0.5× at
                    // the left.
                    light_gradient: (0.5, 0.15),
                    ..SensorParams::default()
                },
            ),
        };
        let extras = (0..frames)
            .map(|i| {
                let t = i as f64 / fps;
                match name {
                    ScenarioName::HoverMoving => FrameExtras {
                        marker_on_ground: hover_marker_placement(t, &ph),
                        occluders: Vec::new(),
                        sun: None,
                    },
                    ScenarioName::HoverReal => {
                        let (x, y, spin) = hover_marker_placement(t, &ph);
                        FrameExtras {
                            marker_on_ground: (3.0 * x, 3.0 * y, spin),
                            occluders: Vec::new(),
                            sun: None,
                        }
                    }
                    ScenarioName::HoverKicked => FrameExtras {
                        marker_on_ground: kicked_marker_placement(t, &ph),
                        occluders: Vec::new(),
                        sun: None,
                    },
                    ScenarioName::OcclusionReal => FrameExtras {
                        marker_on_ground: (0.0, 0.0, 0.0),
                        occluders: vec![
                            // A dark bag carried across 0.5 m up, over the marker at 35%.
                            Occluder {
                                center_m: (1.0 * (t - 0.35 * duration), -0.15),
                                half_size_m: (0.3, 0.22),
                                angle_rad: 0.5,
                                height_m: 0.5,
                                albedo: 0.05,
                            },
                            // A person-sized board 1.4 m up the other way, at 70%.
                            Occluder {
                                center_m: (0.2, -1.3 * (t - 0.7 * duration)),
                                half_size_m: (0.35, 0.22),
                                angle_rad: -0.3,
                                height_m: 1.4,
                                albedo: 0.25,
                            },
                        ],
                        sun: Some(Sun {
                            slope: (0.7, -0.5),
                            shadow_light: 0.35,
                        }),
                    },
                    ScenarioName::Occlusion => FrameExtras {
                        marker_on_ground: (0.0, 0.0, 0.0),
                        occluders: vec![Occluder {
                            // Crosses at 1.25 m/s, centred over the marker mid-flight.
                            center_m: (OCCLUDER_SPEED_MPS * (t - 0.5 * duration), 0.1),
                            half_size_m: (0.9, 0.9),
                            angle_rad: 0.2,
                            height_m: 0.4,
                            albedo: 0.35,
                        }],
                        // Sun about 50° from the zenith: the board's shadow crosses the marker
                        // before the board does.
                        sun: Some(Sun {
                            slope: (-1.2, -0.4),
                            shadow_light: 0.4,
                        }),
                    },
                    _ => FrameExtras::default(),
                }
            })
            .collect();
        let (ground_photo, prints) = if name.real_ground() {
            let library = GroundLibrary::locate(ground_dir)?;
            let (photos, gain, patch_m) = if name == ScenarioName::NightFisheye {
                (&NIGHT_GROUND[..], 0.7, 4.0)
            } else {
                (&DAY_GROUND[..], 1.0, 3.0)
            };
            let photo = library.patchwork(photos, gain, patch_m, seed as u32 ^ 0x9A7C)?;
            let mut prints: Vec<(Arc<MipMap>, f64)> = clutter_prints()
                .iter()
                .zip(PRINT_SIDES_M)
                .map(|((_, print), side)| (Arc::new(MipMap::from_print(print)), side))
                .collect();
            for (file, side) in PHOTO_PRINTS {
                prints.push((Arc::new(MipMap::from_print(&library.load(file)?)), side));
            }
            (Some(photo), prints)
        } else {
            (None, Vec::new())
        };
        Ok(Self {
            name,
            camera,
            fps,
            poses,
            marker_present: name != ScenarioName::Empty,
            ground,
            sensor,
            seed,
            extras,
            exposure_poses,
            ground_photo,
            prints,
            gyro_yaw_drift: if name == ScenarioName::TetheredHover {
                gyro_drift(
                    frames,
                    fps,
                    GYRO_YAW_BIAS_DEG_PER_S.to_radians(),
                    GYRO_YAW_WALK_DEG_PER_SQRT_S.to_radians(),
                    seed,
                )
            } else {
                Vec::new()
            },
        })
    }

    /// Timestamp of frame `i`, seconds.
    pub fn time_s(&self, i: usize) -> f64 {
        i as f64 / self.fps
    }

    /// The scene of this scenario with `family`'s marker (or none for `empty`).
    pub fn scene(&self, family: &dyn AnyFamily, texture_px: usize) -> Scene {
        let ground_seed = (self.seed as u32) ^ 0x00C0_FFEE;
        let mut scene = if self.marker_present {
            Scene::with_marker(family, texture_px, self.ground, ground_seed)
        } else {
            Scene {
                marker: None,
                side_m: family.side_m(),
                ground: self.ground,
                ground_seed,
                decals: Vec::new(),
                ground_photo: None,
                points: Default::default(),
            }
        };
        if self.name == ScenarioName::Clutter {
            scene.decals = clutter_decals(family, texture_px);
        }
        if let Some(photo) = &self.ground_photo {
            scene.ground_photo = Some(photo.clone());
            let side = family.side_m();
            scene.decals = place_prints(&self.prints, side, CLUTTER_REACH_M, self.seed);
            if self.name == ScenarioName::HoverKicked {
                scene.decals.extend(toy_decals(family, texture_px));
            }
            // Objects lie in the marker's frame: none where the marker moves.
            if !matches!(
                self.name,
                ScenarioName::HoverReal | ScenarioName::HoverKicked
            ) {
                let objects = clutter_objects(side, CLUTTER_REACH_M, self.seed);
                scene.points.dots.extend(objects.dots);
                scene.points.balls.extend(objects.balls);
            }
        }
        scene
    }

    /// Renders frame `i` (which must be below `poses.len()`) and computes its truth.
    pub fn render_frame(
        &self,
        i: usize,
        renderer: &Renderer,
        scene: &Scene,
    ) -> (GrayImage, FrameTruth) {
        let (image, truth) = self.render_frame_as(i, renderer, scene, ColorMode::Gray);
        (image.into_gray(), truth)
    }

    /// [`Self::render_frame`] delivered as `mode` says (gray, RGB or the raw Bayer mosaic).
    pub fn render_frame_as(
        &self,
        i: usize,
        renderer: &Renderer,
        scene: &Scene,
        mode: ColorMode,
    ) -> (RenderedImage, FrameTruth) {
        let pose = &self.poses[i];
        let seed = self.seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ i as u64;
        let none = FrameExtras::default();
        let extras = self.extras.get(i).unwrap_or(&none);
        let poses = match self.exposure_poses.get(i) {
            Some(sub) if sub.len() > 1 => sub.as_slice(),
            _ => std::slice::from_ref(pose),
        };
        let image = renderer.render_exposure(scene, poses, &self.sensor, seed, extras, mode);
        (
            image,
            frame_truth_with(&self.camera, pose, scene.side_m, &extras.occluders),
        )
    }
}

impl Scenario {
    /// `scene` (this scenario's, from [`Self::scene`]) with a point pattern on a board of side
    /// `side_m` in place of the marker (`sim --points`, and the `leds` family's flights): the
    /// pattern among the scenario's prints and objects, or, where the marker is absent
    /// (`empty`, `--no-marker`), nothing but the board's side for the truth. An `ir-leds`
    /// scene also holds lamps, a decoy and by day glints ([`super::clutter::lamp_distractors`]),
    /// a `balls` one orange things ([`super::clutter::orange_distractors`]), whether the
    /// pattern is there or not.
    pub fn with_points(&self, scene: Scene, pattern: PointPattern, side_m: f64) -> Scene {
        let mut out = if self.marker_present {
            let mut with = Scene {
                decals: scene.decals,
                ground_photo: scene.ground_photo,
                ..Scene::with_points_sized(pattern, side_m, scene.ground, scene.ground_seed)
            };
            with.points.dots.extend(scene.points.dots);
            with.points.balls.extend(scene.points.balls);
            with
        } else {
            Scene { side_m, ..scene }
        };
        if pattern == PointPattern::IrLeds {
            let daylight = self.sensor.illumination >= 0.5;
            out.points.leds.extend(super::clutter::lamp_distractors(
                side_m, daylight, self.seed,
            ));
        }
        if pattern == PointPattern::Balls {
            let orange = super::clutter::orange_distractors(side_m, self.seed);
            out.points.balls.extend(orange.balls);
            out.points.dots.extend(orange.dots);
        }
        if pattern == PointPattern::Dots {
            out.points
                .dots
                .extend(super::clutter::dot_distractors(side_m, self.seed).dots);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn landing_descends_from_10_m_and_keeps_the_marker_in_view() {
        let cam = CameraPreset::Global640.camera().unwrap();
        let sc = Scenario::new(ScenarioName::LandingDay, cam.clone(), 50, 10.0, 3).unwrap();
        let first = sc.poses[0].camera_position_m();
        let last = sc.poses[49].camera_position_m();
        assert!((first.z - 10.0).abs() < 1e-9 && (last.z - 1.2).abs() < 1e-9);
        for p in &sc.poses {
            assert!(super::super::frame_truth(&cam, p, 1.0).detected);
        }
    }

    #[test]
    fn free_flight_loses_the_marker_and_finds_it_again() {
        let cam = CameraPreset::Global640.camera().unwrap();
        let sc = Scenario::new(ScenarioName::FreeFlight, cam.clone(), 600, 10.0, 2).unwrap();
        let seen: Vec<bool> = sc
            .poses
            .iter()
            .map(|p| super::super::frame_truth(&cam, p, 1.0).detected)
            .collect();
        let visible = seen.iter().filter(|&&v| v).count();
        let comebacks = seen.windows(2).filter(|w| !w[0] && w[1]).count();
        assert!(
            (100..500).contains(&visible),
            "{visible} of 600 frames with the marker"
        );
        assert!(comebacks >= 2, "the marker comes back {comebacks} times");
        let heights: Vec<f64> = sc.poses.iter().map(|p| p.camera_position_m().z).collect();
        let (lo, hi) = heights
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &z| (a.min(z), b.max(z)));
        assert!(lo >= 2.4 && hi <= 10.6 && hi - lo > 5.0, "{lo}..{hi} m");
    }

    #[test]
    fn fisheye_preset_sees_140_degrees() {
        assert!((CameraPreset::Fisheye1280.camera().unwrap().hfov_deg() - 140.0).abs() < 0.1);
    }

    #[test]
    fn real_scenarios_build_over_the_photos_with_their_own_camera() {
        for name in [
            ScenarioName::ClutterReal,
            ScenarioName::OcclusionReal,
            ScenarioName::NightFisheye,
            ScenarioName::BlurFast,
            ScenarioName::ObliqueFar,
            ScenarioName::HoverReal,
            ScenarioName::HoverKicked,
        ] {
            assert!(name.real_ground(), "{}", name.name());
            let cam = name.camera_preset().camera().unwrap();
            let sc = Scenario::new(name, cam.clone(), 12, 10.0, 4).unwrap();
            assert!(
                sc.ground_photo.is_some(),
                "{} has photographed ground",
                name.name()
            );
            let seen = sc
                .poses
                .iter()
                .filter(|p| super::super::frame_truth(&cam, p, 1.0).detected)
                .count();
            assert!(
                seen >= 10,
                "{}: the marker in {seen} of 12 frames",
                name.name()
            );
        }
        assert_eq!(
            ScenarioName::NightFisheye.camera_preset(),
            CameraPreset::Fisheye1280
        );
        assert_eq!(
            ScenarioName::ClutterReal.camera_preset(),
            CameraPreset::Phantom720
        );
        assert_eq!(
            ScenarioName::LandingDay.camera_preset(),
            CameraPreset::Global640
        );
        assert!(!ScenarioName::LandingDay.real_ground());
    }

    #[test]
    fn a_missing_ground_folder_is_a_clear_error() {
        let cam = CameraPreset::Phantom720.camera().unwrap();
        let missing = Path::new("/nonexistent/touchdown-ground");
        let err = Scenario::with_ground_dir(
            ScenarioName::ClutterReal,
            cam.clone(),
            5,
            10.0,
            0,
            Some(missing),
        )
        .unwrap_err();
        assert!(
            err.to_string().contains("/nonexistent/touchdown-ground"),
            "{err}"
        );
        // Procedural scenarios never look for the photos.
        assert!(Scenario::with_ground_dir(
            ScenarioName::LandingDay,
            cam,
            5,
            10.0,
            0,
            Some(missing)
        )
        .is_ok());
    }

    #[test]
    fn rejects_bad_settings() {
        let cam = CameraPreset::Global640.camera().unwrap();
        assert!(Scenario::new(ScenarioName::LandingDay, cam.clone(), 0, 10.0, 0).is_err());
        assert!(Scenario::new(ScenarioName::LandingDay, cam, 5, f64::NAN, 0).is_err());
    }
}
