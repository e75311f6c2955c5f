//! The detector: runs a family's stages on a frame, solves the pose, and times every stage.
//!
//! frame → preprocess (gray) → candidates → identify → keypoints → pose → [`Detection`].
//!
//! The `detect` contract's image quantities come from the pose, through the camera model, so
//! they are defined the same way for every family:
//! - `center_px`: the projection of the marker origin, distortion included;
//! - `direction_deg`: the angle of the image vector from `center_px` to the projection of the
//!   marker point (0.25·S, 0, 0), counter-clockwise from +u as seen on screen,
//!   atan2(−Δv, Δu), in [0, 360).
//!
//! The detector owns every buffer, so after the first frame of a given size it does not
//! allocate (beyond what a family's candidate list grows to).

use std::time::Instant;

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

pub use crate::geometry::center_and_direction;
use crate::geometry::{Camera, MarkerToCamera};
use crate::image::{region_of_box, FrameView, GrayImage, ImageView, Rgb};
use crate::markers::{AnyFamily, Input, Notes, Reads};
use crate::pose::{
    better_planar_pose, refine_lm, solve_planar, Correspondence, LmParams, PoseEstimate,
};

/// The tracked search region extends the marker's bounding box by this fraction of its size on
/// each side, plus [`ROI_MARGIN_PX`] (for motion between frames).
pub const ROI_MARGIN_RATIO: f64 = 0.5;
/// Fixed part of the tracked search margin, pixels.
pub const ROI_MARGIN_PX: f64 = 16.0;
/// A region covering more than this fraction of the frame is not worth cropping.
pub const ROI_MAX_AREA_RATIO: f64 = 0.6;
/// Most rounds of stages 1–4 in one frame (the first and those of
/// [`crate::markers::MarkerFamily::widen_search`]).
pub const MAX_SEARCH_ROUNDS: usize = 8;

/// Rounds of pose-dependent keypoint refinement (each one re-solves the pose). Three: the
/// concentric family's edge points are paired with their circles anew each round (ICP), and
/// the median rotation error on 60 `hover-moving` frames still fell from 0.24° (two rounds)
/// to 0.16° (three; 0.11° with four, at a third more cost).
const REFINE_PASSES: usize = 3;
/// After a refinement pass, a planar solution whose reprojection error is over this many times
/// the other's is given up (twice the ratio within which the two count as the plane's
/// ambiguity, [`crate::pose::AMBIGUITY_RATIO`]).
const DROP_RATIO: f64 = 2.0 * crate::pose::AMBIGUITY_RATIO;

/// Detector parameters shared by every family.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectorParams {
    /// Pose refinement.
    pub lm: LmParams,
    /// A pose whose RMS reprojection error exceeds this many pixels is rejected as a false
    /// detection (default 1.5 px; raise it for very blurred or rolling-shutter footage).
    pub max_reproj_err_px: f64,
    /// At most this many identified candidates go on to keypoints and pose, best first (default 4).
    pub max_identified: usize,
}

impl Default for DetectorParams {
    fn default() -> Self {
        Self {
            lm: LmParams::default(),
            max_reproj_err_px: 1.5,
            max_identified: 4,
        }
    }
}

/// Errors from the detector.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DetectError {
    /// The frame's size does not match the camera calibration.
    #[error(
        "frame is {width}x{height} but the camera is calibrated for {camera_width}x{camera_height}"
    )]
    FrameSize {
        /// Frame width.
        width: usize,
        /// Frame height.
        height: usize,
        /// Calibrated width.
        camera_width: usize,
        /// Calibrated height.
        camera_height: usize,
    },
    /// The family reads colour and the frame is gray.
    #[error(
        "the {family} family reads colour and this frame is gray: give it RGB frames, or \
         --bayer PATTERN for a raw mosaic"
    )]
    NeedsColour {
        /// The family.
        family: &'static str,
    },
    /// A parameter is out of range.
    #[error("detector parameter {name} is {value}, it must be {must}")]
    Invalid {
        /// Name.
        name: &'static str,
        /// Value.
        value: f64,
        /// Allowed range.
        must: &'static str,
    },
}

/// Time spent in each stage of one frame, milliseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimings {
    /// The gray view made from a colour frame or a mosaic (zero for gray input, or for a
    /// family that reads colour only).
    pub preprocess_ms: f64,
    /// Candidate search.
    pub candidates_ms: f64,
    /// Identification of every candidate.
    pub identify_ms: f64,
    /// Keypoint refinement.
    pub keypoints_ms: f64,
    /// Pose solving and checking.
    pub pose_ms: f64,
    /// Everything.
    pub total_ms: f64,
}

/// A detected marker.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    /// Projection of the marker origin, pixels.
    pub center_px: Vector2<f64>,
    /// See the module docs, degrees in [0, 360).
    pub direction_deg: f64,
    /// The pose and its quality (`estimate.inliers` counts every point the pose was solved
    /// from: the keypoints and any outline points a family adds).
    pub estimate: PoseEstimate,
    /// The family's keypoints the pose was solved from, in the family's order, refined.
    pub keypoints: Keypoints,
}

/// Most keypoints a [`Detection`] keeps (the families have 4, 9 and 12).
pub const MAX_KEYPOINTS: usize = 16;

/// A detection's keypoints, held without a heap allocation (a frame's result allocates
/// nothing); reads as a slice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keypoints {
    points: [Correspondence; MAX_KEYPOINTS],
    len: usize,
}

impl Keypoints {
    /// The first [`MAX_KEYPOINTS`] of `points`.
    pub fn from_slice(points: &[Correspondence]) -> Self {
        let none = Correspondence {
            marker_m: Vector3::zeros(),
            image_px: Vector2::zeros(),
        };
        let mut out = Self {
            points: [none; MAX_KEYPOINTS],
            len: points.len().min(MAX_KEYPOINTS),
        };
        out.points[..out.len].copy_from_slice(&points[..out.len]);
        out
    }
}

impl std::ops::Deref for Keypoints {
    type Target = [Correspondence];
    fn deref(&self) -> &[Correspondence] {
        &self.points[..self.len]
    }
}

impl std::ops::DerefMut for Keypoints {
    fn deref_mut(&mut self) -> &mut [Correspondence] {
        &mut self.points[..self.len]
    }
}

/// What one frame gave.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameResult {
    /// The marker, when found.
    pub detection: Option<Detection>,
    /// Stage timings.
    pub timings: StageTimings,
    /// Candidates found by stage 1.
    pub candidates: usize,
    /// Candidates that passed identification.
    pub identified: usize,
    /// What the family reports about the frame (altitude phase, day or night, pose method,
    /// …: [`crate::markers::MarkerFamily::notes`]).
    pub notes: Notes,
}

/// Runs one marker family on frames from one camera.
pub struct Detector {
    family: Box<dyn AnyFamily>,
    camera: Camera,
    params: DetectorParams,
    /// The gray view of a colour frame or a mosaic, and the mosaic conversion's rows.
    gray: GrayImage,
    mosaic_rows: Vec<i32>,
    /// Candidates found and identified in the last frame.
    counts: (usize, usize),
    correspondences: Vec<Correspondence>,
    /// Keypoints of the two poses being tried, and of the best so far.
    trials: [Vec<Correspondence>; 2],
    chosen: Vec<Correspondence>,
}

impl Detector {
    /// A detector for `family` seen through `camera`; checks the parameters.
    pub fn new(
        family: Box<dyn AnyFamily>,
        camera: Camera,
        params: DetectorParams,
    ) -> Result<Self, DetectError> {
        if !(params.max_reproj_err_px.is_finite() && params.max_reproj_err_px > 0.0) {
            return Err(DetectError::Invalid {
                name: "max_reproj_err_px",
                value: params.max_reproj_err_px,
                must: "positive",
            });
        }
        if params.max_identified == 0 {
            return Err(DetectError::Invalid {
                name: "max_identified",
                value: 0.0,
                must: "at least 1",
            });
        }
        Ok(Self {
            family,
            camera,
            params,
            gray: GrayImage::default(),
            mosaic_rows: Vec::new(),
            counts: (0, 0),
            correspondences: Vec::new(),
            trials: Default::default(),
            chosen: Vec::new(),
        })
    }

    /// The family.
    pub fn family(&self) -> &dyn AnyFamily {
        self.family.as_ref()
    }

    /// The family's own per-detector state ([`crate::markers::MarkerFamily::Scratch`]) as
    /// left by the last frame, when the family's scratch is a `T`.
    pub fn family_scratch<T: 'static>(&self) -> Option<&T> {
        self.family.own_scratch().downcast_ref()
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The camera's height above the marker plane from outside the vision system (a rangefinder,
    /// the autopilot, `--altitude-m`), used by families that adapt to it (the helipad's altitude
    /// phases); `None` to go back to the height of the last detection.
    pub fn set_altitude_hint(&mut self, altitude_m: Option<f64>) {
        self.family.context_mut().altitude_hint_m =
            altitude_m.filter(|a| a.is_finite() && *a > 0.0);
    }

    /// The marker plane's expected normal in camera coordinates ("up" for a level marker, from
    /// the vehicle's attitude and the camera's mount; see
    /// [`crate::geometry::CameraMount::up_in_camera`]), which settles the plane's two-fold
    /// pose ambiguity when the image does not ([`crate::pose::better_planar_pose`]) and the
    /// helipad ring's; `None` (or a vector that is not finite and non-zero) to go without.
    /// It holds until set again.
    pub fn set_up_hint(&mut self, up_camera: Option<Vector3<f64>>) {
        self.family.context_mut().up_camera = up_camera
            .filter(|u| u.iter().all(|v| v.is_finite()) && u.norm() > 0.0)
            .map(|u| u.normalize());
    }

    /// Detects the marker near where `expected` puts it: first in a region around the projected
    /// marker (its bounding box grown by [`ROI_MARGIN_RATIO`] on each side), then, when that
    /// finds nothing or the region would cover most of the frame, in the whole frame. Inside
    /// the region the family sees a cropped image through the matching cropped camera, so the
    /// pose is the same as in the full frame; pixel outputs are full-frame pixels.
    ///
    /// A marker that looks the same after a turn about its normal (the helipad's "H") is
    /// reported in the orientation nearest `expected`.
    pub fn detect_near(
        &mut self,
        frame: &ImageView<'_, u8>,
        expected: Option<&MarkerToCamera>,
    ) -> Result<FrameResult, DetectError> {
        self.detect_near_frame(&FrameView::Gray(*frame), expected)
    }

    /// [`Self::detect_near`] on a frame in any form: gray, RGB or a raw mosaic. The gray view a
    /// family reads is made once, from the whole frame, before any region is cut from it; a
    /// family that reads colour gets the frame's colour without a copy, and a gray frame is an
    /// error for it ([`DetectError::NeedsColour`]).
    pub fn detect_near_frame(
        &mut self,
        frame: &FrameView<'_>,
        expected: Option<&MarkerToCamera>,
    ) -> Result<FrameResult, DetectError> {
        let start = Instant::now();
        self.check_size(frame.width(), frame.height())?;
        let reads = self.family.reads();
        if reads.colour() && !frame.is_colour() {
            return Err(DetectError::NeedsColour {
                family: self.family.name(),
            });
        }
        let mut gray = std::mem::take(&mut self.gray);
        let mut preprocess_ms = 0.0;
        let result = {
            let gray_view = match frame {
                _ if !reads.gray() => ImageView::default(),
                FrameView::Gray(v) => *v,
                FrameView::Bayer(v, _) if reads == Reads::GrayOrMosaic => *v,
                other => {
                    let t = Instant::now();
                    other.gray_into(&mut self.mosaic_rows, &mut gray);
                    preprocess_ms = ms_since(t);
                    gray.view()
                }
            };
            let input = Input {
                gray: gray_view,
                colour: reads.colour().then_some(*frame),
            };
            self.detect_input_near(&input, expected)
        };
        self.gray = gray;
        let mut r = result?;
        if let (Some(e), Some(d)) = (expected, r.detection.as_mut()) {
            self.align_symmetry(d, e);
        }
        r.timings.preprocess_ms = preprocess_ms;
        r.timings.total_ms = ms_since(start);
        Ok(r)
    }

    /// Of the marker's equivalent orientations (turns by 360°/n about its normal for an n-fold
    /// symmetric marker), puts `d` in the one nearest `expected`, its keypoints' marker points
    /// turned with it.
    fn align_symmetry(&self, d: &mut Detection, expected: &MarkerToCamera) {
        let n = self.family.rotational_symmetry();
        if n < 2 {
            return;
        }
        let pose = d.estimate.marker_to_camera;
        let best = pose.nearest_turn(expected, n);
        if best == 0 {
            return;
        }
        d.estimate.marker_to_camera = pose.turned(best, n);
        let q = pose.rotation.inverse() * d.estimate.marker_to_camera.rotation;
        // X_cam = R·X = (R·Q)·(Q⁻¹·X): each marker point is turned back.
        for c in d.keypoints.iter_mut() {
            c.marker_m = q.inverse() * c.marker_m;
        }
        // The covariance is over a left (camera-side) perturbation of R, the same for R·Q.
        if let Some((c, dir)) = center_and_direction(
            &self.camera,
            &d.estimate.marker_to_camera,
            self.family.side_m(),
        ) {
            d.center_px = c;
            d.direction_deg = dir;
        }
    }

    /// Stages 1–4 in the region round `expected`, then in the whole frame (see
    /// [`Self::detect_near`]); `input` is the whole frame, of the camera's size.
    fn detect_input_near(
        &mut self,
        input: &Input<'_>,
        expected: Option<&MarkerToCamera>,
    ) -> Result<FrameResult, DetectError> {
        let region = expected.and_then(|p| self.region_around(p));
        if let Some((col, row, w, h)) = region {
            let view = input
                .roi(col, row, w, h)
                .expect("the region is clamped to the camera's size, which is the frame's");
            let full = self.camera.clone();
            if let Ok(cropped) = full.cropped(col, row, w, h) {
                self.camera = cropped;
                let result = self.detect_input(&view);
                self.camera = full;
                if let Ok(mut r) = result {
                    if let Some(mut d) = r.detection.take() {
                        let offset = Vector2::new(col as f64, row as f64);
                        if let Some((center_px, direction_deg)) = center_and_direction(
                            &self.camera,
                            &d.estimate.marker_to_camera,
                            self.family.side_m(),
                        ) {
                            for c in d.keypoints.iter_mut() {
                                c.image_px += offset;
                            }
                            r.detection = Some(Detection {
                                center_px,
                                direction_deg,
                                ..d
                            });
                            return Ok(r);
                        }
                    }
                }
            }
        }
        self.detect_input(input)
    }

    /// The search region for a marker at `pose`: (col, row, width, height), or `None` when the
    /// marker does not project or the region would cover most of the frame.
    fn region_around(&self, pose: &MarkerToCamera) -> Option<(usize, usize, usize, usize)> {
        let half = self.family.side_m() / 2.0;
        let (mut u0, mut v0, mut u1, mut v1) = (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        );
        for (x, y) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            let p = self
                .camera
                .project(&pose.apply(&Vector3::new(x * half, y * half, 0.0)))?;
            u0 = u0.min(p.x);
            v0 = v0.min(p.y);
            u1 = u1.max(p.x);
            v1 = v1.max(p.y);
        }
        let margin = ROI_MARGIN_RATIO * (u1 - u0).max(v1 - v0) + ROI_MARGIN_PX;
        region_of_box(
            (u0 - margin, v0 - margin, u1 + margin, v1 + margin),
            self.camera.width(),
            self.camera.height(),
            ROI_MAX_AREA_RATIO,
        )
    }

    /// Detects the marker in an RGB frame (its gray view BT.601 luma).
    pub fn detect_rgb(&mut self, frame: &ImageView<'_, Rgb>) -> Result<FrameResult, DetectError> {
        self.detect_frame(&FrameView::Rgb(*frame))
    }

    /// Detects the marker in a gray frame.
    pub fn detect(&mut self, frame: &ImageView<'_, u8>) -> Result<FrameResult, DetectError> {
        self.detect_frame(&FrameView::Gray(*frame))
    }

    /// Detects the marker in a frame in any form (see [`Self::detect_near_frame`]).
    pub fn detect_frame(&mut self, frame: &FrameView<'_>) -> Result<FrameResult, DetectError> {
        self.detect_near_frame(frame, None)
    }

    fn check_size(&self, width: usize, height: usize) -> Result<(), DetectError> {
        if width != self.camera.width() || height != self.camera.height() {
            return Err(DetectError::FrameSize {
                width,
                height,
                camera_width: self.camera.width(),
                camera_height: self.camera.height(),
            });
        }
        Ok(())
    }

    /// Stages 1–4 on `input`, of the (possibly cropped) camera's size, and the family's
    /// frame hooks.
    fn detect_input(&mut self, input: &Input<'_>) -> Result<FrameResult, DetectError> {
        let start = Instant::now();
        self.check_size(input.width(), input.height())?;
        let mut timings = StageTimings::default();
        let context = self.family.context_mut();
        context.focal_px = self.camera.fx().min(self.camera.fy());
        // A clone without a heap allocation (the camera is plain numbers).
        context.camera = Some(self.camera.clone());
        self.family.start_frame();

        let mut detection = self.search(input, &mut timings);
        // A family that searched only part of the frame for candidates searches on, step by
        // step, while that gave no marker (a bounded number of times).
        let mut rounds = 1;
        while detection.is_none() && rounds < MAX_SEARCH_ROUNDS && self.family.widen_search() {
            detection = self.search(input, &mut timings);
            rounds += 1;
        }
        self.family
            .frame_done(detection.as_ref().map(|d| &d.estimate.marker_to_camera));
        timings.total_ms = ms_since(start);
        Ok(FrameResult {
            detection,
            timings,
            candidates: self.counts.0,
            identified: self.counts.1,
            notes: self.family.notes(),
        })
    }

    /// Stages 1–4 on `frame`: candidates, identification, then keypoints and pose until one
    /// passes the reprojection check; the stages' times are added to `timings`.
    fn search(&mut self, frame: &Input<'_>, timings: &mut StageTimings) -> Option<Detection> {
        // 1. Candidates.
        let t = Instant::now();
        let found = self.family.candidates(frame);
        timings.candidates_ms += ms_since(t);

        // 2. Identify, best first.
        let t = Instant::now();
        let identified = self.family.identify(frame);
        self.counts = (found, identified);
        timings.identify_ms += ms_since(t);

        // 3–4. Keypoints and pose, until one passes the reprojection check.
        let mut detection = None;
        for id in 0..identified.min(self.params.max_identified) {
            let limit = self
                .family
                .max_reproj_err_px(id, self.params.max_reproj_err_px);
            let (t, found, keypoints_from) = if self.family.solves_own_pose() {
                // The family's own pose stands alone (keypoints and pose in one).
                let t = Instant::now();
                let direct = self
                    .family
                    .direct_pose(id, frame, &self.camera, &mut self.chosen);
                (t, self.checked(direct, limit), self.chosen.len())
            } else {
                let t = Instant::now();
                let ok = self
                    .family
                    .keypoints(id, frame, &self.camera, &mut self.correspondences);
                timings.keypoints_ms += ms_since(t);
                let t = Instant::now();
                let solutions = if ok {
                    solve_planar(&self.correspondences, &self.camera, &self.params.lm)
                        .unwrap_or_default()
                } else {
                    Default::default()
                };
                let up = self.family.context().up_camera;
                // Each planar solution, with its keypoints refined for it where the family
                // depends on the pose (circle centres under perspective): the smaller final
                // error wins. The solutions take their passes in turn, and one whose error after
                // a pass is over `DROP_RATIO` times the other's is refined no further and lost.
                let mut estimates = [None; 2];
                let mut refining = [false; 2];
                for (k, solution) in solutions.iter().enumerate() {
                    self.trials[k].clear();
                    self.trials[k].extend_from_slice(&self.correspondences);
                    estimates[k] = Some(*solution);
                    refining[k] = true;
                }
                for _ in 0..REFINE_PASSES {
                    for k in 0..2 {
                        let Some(estimate) = estimates[k].as_mut().filter(|_| refining[k]) else {
                            continue;
                        };
                        if !self.family.refine_keypoints(
                            id,
                            &self.camera,
                            &estimate.marker_to_camera,
                            &mut self.trials[k],
                        ) {
                            refining[k] = false;
                            continue;
                        }
                        *estimate = refine_lm(
                            &self.trials[k],
                            &self.camera,
                            &estimate.marker_to_camera,
                            &self.params.lm,
                        );
                    }
                    if let [Some(a), Some(b)] = estimates {
                        if a.reproj_err_px > DROP_RATIO * b.reproj_err_px {
                            estimates[0] = None;
                        } else if b.reproj_err_px > DROP_RATIO * a.reproj_err_px {
                            estimates[1] = None;
                        }
                    }
                    if !refining
                        .iter()
                        .zip(&estimates)
                        .any(|(r, e)| *r && e.is_some())
                    {
                        break;
                    }
                }
                let mut best: Option<(usize, PoseEstimate)> = None;
                for (k, estimate) in estimates.iter().enumerate() {
                    let Some(estimate) = *estimate else {
                        continue;
                    };
                    if best
                        .is_none_or(|(_, b)| better_planar_pose(&estimate, &b, up.as_ref(), limit))
                    {
                        best = Some((k, estimate));
                    }
                }
                // Copied, not swapped: each buffer keeps its own capacity, so a warm detector
                // allocates nothing.
                self.chosen.clear();
                if let Some((k, _)) = best {
                    self.chosen.extend_from_slice(&self.trials[k]);
                }
                let mut best = best.map(|(_, b)| b);
                if let Some(b) = best.as_mut() {
                    b.covariance = self.family.covariance(&self.camera, &self.chosen, b);
                }
                let mut found = self.checked(best, limit);
                // The keypoints come first; a family's outline points follow them.
                let mut keypoints_from = self.correspondences.len().min(self.chosen.len());
                if found.is_none() {
                    // No keypoint pose: a pose measured another way, if the family has one; its
                    // keypoints are all it leaves in `chosen`.
                    let direct = self
                        .family
                        .direct_pose(id, frame, &self.camera, &mut self.chosen);
                    found = self.checked(direct, limit);
                    keypoints_from = self.chosen.len();
                }
                (t, found, keypoints_from)
            };
            timings.pose_ms += ms_since(t);
            if let Some((estimate, center_px, direction_deg)) = found {
                detection = Some(Detection {
                    center_px,
                    direction_deg,
                    estimate,
                    keypoints: Keypoints::from_slice(&self.chosen[..keypoints_from]),
                });
                break;
            }
        }
        detection
    }
}

impl Detector {
    /// `estimate` when it passes the reprojection check (an RMS error within `limit_px`) and
    /// the marker's centre projects, with that centre and the direction (see the module docs).
    fn checked(
        &self,
        estimate: Option<PoseEstimate>,
        limit_px: f64,
    ) -> Option<(PoseEstimate, Vector2<f64>, f64)> {
        let e = estimate.filter(|e| e.reproj_err_px <= limit_px)?;
        center_and_direction(&self.camera, &e.marker_to_camera, self.family.side_m())
            .map(|(c, d)| (e, c, d))
    }
}

fn ms_since(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
