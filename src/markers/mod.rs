//! Marker families behind one trait.
//!
//! A family knows its geometry in the marker frame (metres, see [`crate::geometry::transform`]),
//! how to draw itself, and three detection stages: [`MarkerFamily::candidates`] (shapes in the
//! frame that could be the marker), [`MarkerFamily::identify`] (verify one and fix its
//! orientation) and [`MarkerFamily::keypoints`] (ordered, refined image points paired with marker
//! points). Everything after keypoints — pose, filtering, output — is shared code
//! ([`crate::pose`], [`crate::tracking`], [`crate::detector`]).
//!
//! A family holds no mutable state; the [`Scratch`] buffers belong to the detector.

pub mod concentric;
pub mod helipad;
pub mod square;

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::geometry::{Camera, MarkerToCamera};
use crate::image::{GrayImage, ImageView};
use crate::imgproc::contours::Contours;
use crate::imgproc::integral::RowBand;
use crate::pose::{Correspondence, PoseEstimate};

pub use concentric::{ConcentricMarker, ConcentricParams};
pub use helipad::{HelipadMarker, HelipadParams};
pub use square::{SquareMarker, SquareParams};

/// The marker families this build can detect. New families add a variant here.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    /// A black square with a white margin and one white orientation square inside: the border
    /// geometry of ArUco and AprilTag tags.
    Square,
    /// Paper 000's concentric circles with four asymmetric inner circles and a nested,
    /// colour-inverted replica.
    Concentric,
    /// The international landing pad: a block letter "H" in a circle (papers 002 and 003).
    Helipad,
}

impl Family {
    /// The family's name in the `detect` contract.
    pub fn name(&self) -> &'static str {
        match self {
            Family::Square => "square",
            Family::Concentric => "concentric",
            Family::Helipad => "helipad",
        }
    }

    /// The family with default parameters for a marker of side `side_m` metres.
    pub fn build(&self, side_m: f64) -> Result<Box<dyn MarkerFamily>, MarkerError> {
        self.build_with(side_m, &FamilyOptions::default())
    }

    /// The family for a marker of side `side_m` metres with the options a user can set on the
    /// command line (each family takes those that concern it).
    pub fn build_with(
        &self,
        side_m: f64,
        options: &FamilyOptions,
    ) -> Result<Box<dyn MarkerFamily>, MarkerError> {
        match self {
            Family::Square => Ok(Box::new(SquareMarker::new(
                side_m,
                SquareParams::default(),
            )?)),
            Family::Concentric => Ok(Box::new(ConcentricMarker::new(
                side_m,
                ConcentricParams::default(),
            )?)),
            Family::Helipad => Ok(Box::new(HelipadMarker::new(
                side_m,
                HelipadParams {
                    mode: options.light,
                    delta_m: options.delta_m,
                    ..HelipadParams::default()
                },
            )?)),
        }
    }
}

/// Family options a user can set on the command line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FamilyOptions {
    /// Day, night or automatic processing (`helipad`).
    pub light: LightMode,
    /// Paper 003's altitude unit Δ in metres (`helipad`).
    pub delta_m: f64,
}

impl Default for FamilyOptions {
    fn default() -> Self {
        Self {
            light: LightMode::Auto,
            delta_m: 1.0,
        }
    }
}

/// Errors in marker parameters.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MarkerError {
    /// A parameter is out of range.
    #[error("marker parameter {name} is {value}, it must be {must}")]
    Invalid {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        must: &'static str,
    },
}

/// Checks that a parameter is finite and positive.
pub(crate) fn check_positive(name: &'static str, value: f64) -> Result<(), MarkerError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(MarkerError::Invalid {
            name,
            value,
            must: "positive and finite",
        })
    }
}

/// Renders a printed marker of side `side_m` as an N×N image from `is_white(x, y)` (marker-frame
/// metres), with 4×4 samples per texel so that edges get their exact coverage for any N.
pub(crate) fn render_print(
    px: usize,
    side_m: f64,
    is_white: impl Fn(f64, f64) -> bool,
) -> GrayImage {
    render_print_levels(px, side_m, 0, 255, is_white)
}

/// [`render_print`] with the ink at gray level `dark` and the pattern at `bright`.
pub(crate) fn render_print_levels(
    px: usize,
    side_m: f64,
    dark: u8,
    bright: u8,
    is_bright: impl Fn(f64, f64) -> bool,
) -> GrayImage {
    const SS: usize = 4;
    let n = px as f64;
    let span = usize::from(bright.saturating_sub(dark));
    GrayImage::from_fn(px, px, |c, r| {
        let mut on = 0;
        for sy in 0..SS {
            for sx in 0..SS {
                let u = c as f64 + (sx as f64 + 0.5) / SS as f64;
                let v = r as f64 + (sy as f64 + 0.5) / SS as f64;
                on += usize::from(is_bright(
                    u / n * side_m - side_m / 2.0,
                    side_m / 2.0 - v / n * side_m,
                ));
            }
        }
        dark + ((on * span + SS * SS / 2) / (SS * SS)) as u8
    })
}

/// Something in the frame that may be a marker.
// Candidates live in a Vec the detector reuses; boxing the big variant would cost an
// allocation per candidate per frame.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Candidate {
    /// A convex quadrilateral, corners in pixels, clockwise on screen.
    Quad {
        /// Coarse corners.
        corners_px: [Vector2<f64>; 4],
    },
    /// Nested levels of the concentric marker, the biggest first.
    Concentric(concentric::ConcentricCandidate),
    /// The twelve corners of a helipad's "H".
    Helipad(helipad::HelipadCandidate),
}

/// A verified candidate with its orientation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Identified {
    /// The candidate, with its points reordered to match the family's keypoints.
    pub candidate: Candidate,
    /// How sure the family is, higher is better (family-specific scale).
    pub score: f64,
}

/// Reusable buffers the detector owns and lends to the family's stages.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    /// The adaptive threshold's box sums (a band of the frame's integral image).
    pub threshold_band: RowBand,
    /// A binary image (255 = foreground).
    pub binary: GrayImage,
    /// Traced contours.
    pub contours: Contours,
    /// Work stack of the polygon approximation.
    pub polygon_stack: Vec<(usize, usize)>,
    /// Polygon vertices (indices into a contour).
    pub polygon: Vec<usize>,
    /// A blurred copy of the frame.
    pub blurred: GrayImage,
    /// Work row of the blur.
    pub blur_tmp: Vec<u16>,
    /// Branch points removed from an edge map.
    pub junctions: Vec<u32>,
    /// Canny's buffers.
    pub canny: crate::imgproc::canny::CannyScratch,
    /// Ellipses fitted to contours.
    pub ellipses: Vec<concentric::ContourEllipse>,
    /// Levels of the concentric marker found in a frame, and whether each was merged yet.
    pub levels: Vec<(concentric::LevelFits, bool)>,
    /// Which concentric levels the pose uses, from frame to frame.
    pub level_switch: concentric::LevelSwitch,
    /// Work list of points.
    pub points: Vec<Vector2<f64>>,
    /// Edge points for sub-pixel fitting.
    pub edge_points: Vec<Vector2<f64>>,
    /// Sub-pixel edge points of the concentric marker's circles, with the circle each lies on.
    pub circle_points: Vec<concentric::CirclePoint>,
    /// Per circle point under the current pose: (its plane point relative to its circle's
    /// centre, metres; signed image distance from the circle, pixels).
    pub circle_pairs: Vec<(Vector2<f64>, f64)>,
    /// Work list of residuals (for medians).
    pub residuals: Vec<f64>,
    /// A low-light-enhanced copy of the frame.
    pub enhanced: GrayImage,
    /// Work rows of the separable filters.
    pub filter_tmp: Vec<u32>,
    /// What the detector knows about this frame beyond its pixels.
    pub context: FrameContext,
    /// What the family reports about how it processed the frame.
    pub notes: FrameNotes,
    /// The helipad validator's activations.
    pub validator: helipad::cnn::ValidatorScratch,
    /// A region of interest resampled for the validator.
    pub roi: Vec<f32>,
    /// An eroded copy of `binary`.
    pub eroded: GrayImage,
    /// Work image of the erosion.
    pub morph_tmp: GrayImage,
    /// The frame at half resolution.
    pub half: GrayImage,
    /// The buffers of a search at half resolution (made on first use).
    pub coarse: Option<Box<Scratch>>,
    /// The candidates found at half resolution.
    pub coarse_found: Vec<Candidate>,
}

/// What the detector knows about a frame beyond its pixels, for families that adapt to it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameContext {
    /// Camera height above the marker plane from an external source (`--altitude-m`, the
    /// autopilot), metres.
    pub altitude_hint_m: Option<f64>,
    /// Camera height above the marker plane from the last detection, metres.
    pub previous_altitude_m: Option<f64>,
    /// Whether the last frame was processed as a night frame (for the day/night hysteresis).
    pub night: bool,
    /// Focal length of the camera the frame comes from, pixels (the smaller of fx, fy).
    pub focal_px: f64,
    /// The marker plane's expected normal in camera coordinates (a unit vector toward the
    /// camera, out of the printed side): "up" from the vehicle's attitude and the camera's
    /// mount, for a marker lying level. It settles the two-fold ambiguities of a plane's pose
    /// (paper 002 takes gravity from the IMU for the circle's).
    pub up_camera: Option<Vector3<f64>>,
}

/// How a family processed a frame, reported in the output.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct FrameNotes {
    /// Paper 003's altitude phase the frame was processed in.
    pub altitude_phase: Option<AltitudePhase>,
    /// Day or night processing.
    pub light: Option<LightMode>,
    /// Which pose the detection reports.
    pub pose_method: Option<PoseMethod>,
    /// Which levels of a nested marker the pose was solved from.
    pub marker_level: Option<MarkerLevel>,
    /// Where the candidates' edges were found (`concentric`).
    pub edge_search: Option<EdgeSearch>,
}

/// Where a family found its candidates' edges (`concentric`, see
/// [`ConcentricParams::coarse_first`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeSearch {
    /// The frame at half resolution: the marker was big enough there.
    HalfResolution,
    /// The full resolution, in the region round what the half resolution found.
    Region,
    /// The whole frame at full resolution, its strong edges only.
    StrongEdges,
    /// The whole frame at full resolution.
    WholeFrame,
}

/// The levels of a nested marker (`concentric`) a pose was solved from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MarkerLevel {
    /// The outer marker alone.
    Outer,
    /// The inverted replica inside it alone.
    Inner,
    /// Both.
    Both,
}

/// Paper 003's altitude phases (section 5.2.1), in units of Δ.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AltitudePhase {
    /// Above 8Δ.
    Approaching,
    /// 3Δ to 8Δ.
    Hovering,
    /// 1Δ to 3Δ.
    Descending,
    /// Below 1Δ.
    TouchDown,
}

impl AltitudePhase {
    /// The phase of a camera `altitude_m` above the marker, with Δ = `delta_m`.
    pub fn of(altitude_m: f64, delta_m: f64) -> Self {
        let a = altitude_m / delta_m;
        if a > 8.0 {
            AltitudePhase::Approaching
        } else if a > 3.0 {
            AltitudePhase::Hovering
        } else if a > 1.0 {
            AltitudePhase::Descending
        } else {
            AltitudePhase::TouchDown
        }
    }
}

/// Day or night processing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum LightMode {
    /// Daylight: the frame as it is.
    Day,
    /// Night: low-light enhancement and noise filtering first.
    Night,
    /// Chosen per frame from the image brightness, with hysteresis.
    Auto,
}

/// Which measurement the reported pose comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseMethod {
    /// PnP on the family's keypoints.
    Keypoints,
    /// Keypoints and the circle's conic together.
    KeypointsAndConic,
    /// The circle's conic alone for the position and the plane's normal (paper 002, eq. 5–8),
    /// the family's axis for the yaw: the keypoints could not be refined or their pose failed
    /// the reprojection check.
    Conic,
}

/// A landing-marker family.
pub trait MarkerFamily: Send + Sync {
    /// The family's name in the `detect` contract.
    fn name(&self) -> &'static str;

    /// Side of the marker's square, metres: the printed texture covers [−S/2, S/2]².
    fn side_m(&self) -> f64;

    /// The printable marker as an N×N image covering the whole square (see the contract in
    /// [`crate::detector`]): texel (c, r) covers X = (c + 0.5)/N·S − S/2, Y = S/2 − (r + 0.5)/N·S.
    fn texture(&self, px: usize) -> GrayImage;

    /// The marker as an SVG document, in millimetres.
    fn svg(&self) -> String;

    /// The 3D keypoints in the marker frame, metres, in the order [`Self::keypoints`] returns them.
    fn keypoints_m(&self) -> &[Vector3<f64>];

    /// Stage 1: candidate shapes in the frame, appended to `out` (cleared by the caller).
    fn candidates(
        &self,
        frame: &ImageView<'_, u8>,
        scratch: &mut Scratch,
        out: &mut Vec<Candidate>,
    );

    /// Stage 2: verifies a candidate and fixes its orientation; `None` when it is not the marker.
    /// `scratch` holds what stage 1 left in it (for example a preprocessed copy of the frame).
    fn identify(
        &self,
        frame: &ImageView<'_, u8>,
        scratch: &mut Scratch,
        candidate: &Candidate,
    ) -> Option<Identified>;

    /// Stage 3: refined keypoints paired with marker points, appended to `out` (cleared first).
    /// Returns false when refinement fails.
    fn keypoints(
        &self,
        frame: &ImageView<'_, u8>,
        camera: &Camera,
        identified: &Identified,
        scratch: &mut Scratch,
        out: &mut Vec<Correspondence>,
    ) -> bool;

    /// n when the marker looks the same after a turn of 360°/n about its normal (the pose is then
    /// ambiguous by those turns); 1, the default, for a marker whose yaw is unambiguous.
    fn rotational_symmetry(&self) -> usize {
        1
    }

    /// Called once per frame after the pose stage with the detection's pose, if any; a family may
    /// record what it learned in `scratch.notes`. The default does nothing.
    fn frame_done(&self, _pose: Option<&MarkerToCamera>, _scratch: &mut Scratch) {}

    /// Called when stages 1–4 found no marker: whether the family searched only part of the
    /// frame for candidates (a coarse search first) and would search all of it, as the next
    /// [`Self::candidates`] call of this frame then does (it can tell from what it noted in
    /// `scratch.notes`, which start empty each frame). The default: no.
    fn widen_search(&self, _scratch: &mut Scratch) -> bool {
        false
    }

    /// Instead of stages 3–4, optional: a pose measured without PnP on the keypoints (the
    /// helipad's, from its ring's conic), tried for a candidate whose keypoints failed or whose
    /// keypoint pose failed the reprojection check. The keypoints as the family saw them go into `out`
    /// (cleared first; the detection reports them); the estimate's `reproj_err_px` is the RMS
    /// image residual of the evidence the pose was measured from, which the detector's
    /// reprojection check applies to. The default has none.
    fn direct_pose(
        &self,
        _frame: &ImageView<'_, u8>,
        _camera: &Camera,
        _identified: &Identified,
        _scratch: &mut Scratch,
        _out: &mut Vec<Correspondence>,
    ) -> Option<PoseEstimate> {
        None
    }

    /// The covariance of the final pose `estimate`, solved from `corrs` (the keypoints, then
    /// any outline points the family added); the default keeps the solver's, which counts
    /// every point's full image residual. A family whose outline points lie on curves, and so
    /// fix the pose only across them, gives its own.
    fn covariance(
        &self,
        _camera: &Camera,
        _corrs: &[Correspondence],
        estimate: &PoseEstimate,
        _scratch: &mut Scratch,
    ) -> Option<nalgebra::Matrix6<f64>> {
        estimate.covariance
    }

    /// Stage 3b, optional: improves the keypoints in `out` once a pose is known (for example the
    /// perspective bias of circle centres) and returns true when it changed them, so that the
    /// pose is solved again. The default changes nothing.
    fn refine_keypoints(
        &self,
        _camera: &Camera,
        _identified: &Identified,
        _pose: &MarkerToCamera,
        _scratch: &mut Scratch,
        _out: &mut Vec<Correspondence>,
    ) -> bool {
        false
    }
}
