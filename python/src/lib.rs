//! Python bindings of touchdown (`import touchdown`): the `detect` contract from NumPy frames.
//!
//! The Python part of the package (`python/touchdown/__init__.py`) re-exports what this module
//! defines; `touchdown/__init__.pyi` documents it for editors. A [`Detector`] releases the GIL
//! while it processes a frame, so detectors in several threads run in parallel; one detector is
//! used by one thread at a time (a second caller while it works gets a `RuntimeError`, not a
//! crash).

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, TryLockError};

use numpy::{PyArray2, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use touchdown::detector::{Detector as RustDetector, DetectorParams};
use touchdown::geometry::{Camera as RustCamera, Distortion};
use touchdown::image::{BayerPattern, FrameView, ImageView, Rgb};
use touchdown::io::jsonl::{DetectRecord, FilteredRecord};
use touchdown::markers::balls::colour::HsvRange;
use touchdown::markers::dots::{self, DotColours};
use touchdown::markers::{parse_clock, Clock, Family, FamilyOptions, LightMode, NightHours};
use touchdown::pipeline::FramePipeline;
use touchdown::tracking::{PoseTracker, TrackParams};

create_exception!(
    _touchdown,
    CameraError,
    PyException,
    "A camera file that cannot be read or describes no valid camera."
);

/// A calibrated camera (intrinsics, distortion, image size).
#[pyclass(module = "touchdown", frozen)]
#[derive(Clone)]
struct Camera {
    inner: RustCamera,
}

#[pymethods]
impl Camera {
    /// A camera from its 3×3 matrix `K` (fx, fy, cx, cy; no skew), its distortion coefficients
    /// (`plumb_bob`: k1 k2 p1 p2 [k3], OpenCV's; `equidistant`: k1 k2 k3 k4, OpenCV's fisheye)
    /// and its image `size` (width, height), as OpenCV's calibration gives them.
    #[new]
    #[pyo3(signature = (k, dist, size, model="plumb_bob"))]
    fn new(k: Vec<Vec<f64>>, dist: Vec<f64>, size: (usize, usize), model: &str) -> PyResult<Self> {
        let bad = |what: String| CameraError::new_err(what);
        if k.len() != 3 || k.iter().any(|row| row.len() != 3) {
            return Err(bad("K must be 3×3".to_string()));
        }
        if k[0][1] != 0.0 || k[1][0] != 0.0 || k[2] != [0.0, 0.0, 1.0] {
            return Err(bad(format!(
                "K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], got {k:?}"
            )));
        }
        // As `touchdown::io::camera_yaml` reads a file's coefficients.
        let distortion = match (model, dist.as_slice()) {
            ("plumb_bob", &[]) => Distortion::None,
            ("plumb_bob", &[k1, k2, p1, p2]) => Distortion::PlumbBob {
                k1,
                k2,
                p1,
                p2,
                k3: 0.0,
            },
            ("plumb_bob", &[k1, k2, p1, p2, k3]) => Distortion::PlumbBob { k1, k2, p1, p2, k3 },
            ("equidistant" | "fisheye", &[k1, k2, k3, k4]) => {
                Distortion::Equidistant { k1, k2, k3, k4 }
            }
            ("plumb_bob", d) => {
                return Err(bad(format!(
                    "plumb_bob needs 4 or 5 coefficients (k1 k2 p1 p2 [k3]), got {}",
                    d.len()
                )))
            }
            ("equidistant" | "fisheye", d) => {
                return Err(bad(format!(
                    "equidistant needs 4 coefficients (k1 k2 k3 k4), got {}",
                    d.len()
                )))
            }
            (other, _) => {
                return Err(bad(format!(
                    "model must be plumb_bob or equidistant, got {other:?}"
                )))
            }
        };
        let (width, height) = size;
        RustCamera::new(
            width, height, k[0][0], k[1][1], k[0][2], k[1][2], distortion,
        )
        .map(|inner| Self { inner })
        .map_err(|e| bad(e.to_string()))
    }

    /// The camera of a ROS `camera_info` YAML file or an OpenCV FileStorage file, as
    /// `touchdown detect --camera` reads it.
    #[staticmethod]
    fn from_yaml(path: PathBuf) -> PyResult<Self> {
        touchdown::io::camera_yaml::read_camera(&path)
            .map(|inner| Self { inner })
            .map_err(|e| CameraError::new_err(e.to_string()))
    }

    /// Image width, pixels.
    #[getter]
    fn width(&self) -> usize {
        self.inner.width()
    }

    /// Image height, pixels.
    #[getter]
    fn height(&self) -> usize {
        self.inner.height()
    }

    /// The 3×3 camera matrix.
    #[getter]
    fn k<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let c = &self.inner;
        let rows = vec![
            vec![c.fx(), 0.0, c.cx()],
            vec![0.0, c.fy(), c.cy()],
            vec![0.0, 0.0, 1.0],
        ];
        Ok(PyArray2::from_vec2(py, &rows)?)
    }

    /// The distortion coefficients, in the model's order.
    #[getter]
    fn dist(&self) -> Vec<f64> {
        self.inner.distortion().coefficients()
    }

    /// The distortion model: `plumb_bob` or `equidistant`.
    #[getter]
    fn model(&self) -> &'static str {
        self.inner.distortion().model_name()
    }

    fn __repr__(&self) -> String {
        format!("Camera({}×{})", self.inner.width(), self.inner.height())
    }
}

/// One frame's result: the fields of `touchdown detect`'s line.
#[pyclass(module = "touchdown", frozen)]
struct Detection {
    record: DetectRecord,
}

fn array2(py: Python<'_>, v: Option<[f64; 2]>) -> Option<Py<PyAny>> {
    v.map(|v| numpy::PyArray1::from_slice(py, &v).into_any().unbind())
}

fn array3(py: Python<'_>, v: Option<[f64; 3]>) -> Option<Py<PyAny>> {
    v.map(|v| numpy::PyArray1::from_slice(py, &v).into_any().unbind())
}

#[pymethods]
impl Detection {
    /// Whether the marker was found.
    #[getter]
    fn detected(&self) -> bool {
        self.record.detected
    }

    /// The marker origin's image `[u, v]`, pixels (a NumPy array), or None.
    #[getter]
    fn center_px(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        array2(py, self.record.center_px)
    }

    /// Direction of the marker's +x axis in the image, degrees in [0, 360), or None.
    #[getter]
    fn direction_deg(&self) -> Option<f64> {
        self.record.direction_deg
    }

    /// Rodrigues vector of R in X_cam = R·X_marker + t, or None.
    #[getter]
    fn rvec(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        array3(py, self.record.rvec)
    }

    /// t, metres, or None.
    #[getter]
    fn tvec(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        array3(py, self.record.tvec)
    }

    /// RMS reprojection error of the pose, pixels, or None.
    #[getter]
    fn reproj_err_px(&self) -> Option<f64> {
        self.record.reproj_err_px
    }

    /// The detector's time on the frame, milliseconds.
    #[getter]
    fn elapsed_ms(&self) -> f64 {
        self.record.elapsed_ms
    }

    /// The keypoints the pose was solved from, an N×2 array of pixels, or None.
    #[getter]
    fn keypoints_px<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let Some(points) = &self.record.keypoints_px else {
            return Ok(None);
        };
        let rows: Vec<Vec<f64>> = points.iter().map(|p| p.to_vec()).collect();
        if rows.is_empty() {
            return Ok(Some(PyArray2::zeros(py, [0, 2], false)));
        }
        Ok(Some(PyArray2::from_vec2(py, &rows)?))
    }

    /// The family's notes on the frame, a dict (the fields of the line the contract does not
    /// name: `helipad`'s `altitude_phase`, `light`, `pose_method`, `concentric`'s
    /// `marker_level`, ...); empty where the family writes none.
    #[getter]
    fn notes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let map: serde_json::Map<String, serde_json::Value> =
            self.record.notes.0.iter().cloned().collect();
        let text = serde_json::to_string(&map).map_err(|e| PyValueError::new_err(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// With `track=True`: the filtered pose after this frame (a `FilteredPose`); None without.
    #[getter]
    fn filtered(&self) -> Option<FilteredPose> {
        self.record
            .filtered
            .clone()
            .map(|record| FilteredPose { record })
    }

    /// The line `touchdown detect` writes for this frame, as a dict (its JSON read back).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.record)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// The line `touchdown detect` writes for this frame, as JSON text.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.record).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    fn __repr__(&self) -> String {
        match self.record.center_px {
            Some([u, v]) if self.record.detected => {
                format!("Detection(detected=True, center_px=[{u:.2}, {v:.2}])")
            }
            _ => "Detection(detected=False)".to_string(),
        }
    }
}

/// The tracker's pose after a frame (`Detection.filtered`): the `filtered` field of the line.
#[pyclass(module = "touchdown", frozen)]
struct FilteredPose {
    record: FilteredRecord,
}

#[pymethods]
impl FilteredPose {
    /// False before the first detection and when the last accepted measurement is stale.
    #[getter]
    fn valid(&self) -> bool {
        self.record.valid
    }

    /// Whether the track is confirmed (`touchdown run` sends only confirmed tracks).
    #[getter]
    fn confirmed(&self) -> bool {
        self.record.confirmed
    }

    /// The filtered translation, metres, or None.
    #[getter]
    fn tvec(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        array3(py, self.record.tvec)
    }

    /// The filtered Rodrigues vector, or None.
    #[getter]
    fn rvec(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        array3(py, self.record.rvec)
    }

    /// The rate of change of `tvec`, m/s, or None.
    #[getter]
    fn velocity_mps(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        array3(py, self.record.velocity_mps)
    }

    fn __repr__(&self) -> String {
        let py_bool = |b: bool| if b { "True" } else { "False" };
        format!(
            "FilteredPose(valid={}, confirmed={})",
            py_bool(self.record.valid),
            py_bool(self.record.confirmed)
        )
    }
}

/// What a frame's array holds.
enum Pixels {
    Gray,
    Rgb,
    Bayer(BayerPattern),
}

/// A marker detector for one family, camera and marker size (optionally tracking).
///
/// Its state sits behind a mutex taken without waiting: a second thread calling `detect` while
/// the first is inside gets a `RuntimeError` (waiting would deadlock: the first caller needs the
/// GIL back to finish, and the second would hold it).
#[pyclass(module = "touchdown", frozen)]
struct Detector {
    state: Mutex<DetectorState>,
    /// The frames given to `detect` so far (readable while a frame is processed).
    frames: AtomicUsize,
}

struct DetectorState {
    /// The detector and, when tracking, the tracker, driven as `touchdown detect` drives them.
    pipeline: FramePipeline,
    frames: usize,
    fps: f64,
    /// A BGR frame reordered, or a strided frame copied.
    scratch: Vec<u8>,
}

fn light_mode(mode: &str) -> PyResult<LightMode> {
    match mode {
        "day" => Ok(LightMode::Day),
        "night" => Ok(LightMode::Night),
        "auto" => Ok(LightMode::Auto),
        _ => Err(PyValueError::new_err(format!(
            "mode must be day, night or auto, got {mode:?}"
        ))),
    }
}

fn bayer_pattern(name: &str) -> PyResult<BayerPattern> {
    match name.to_ascii_uppercase().as_str() {
        "RGGB" => Ok(BayerPattern::Rggb),
        "BGGR" => Ok(BayerPattern::Bggr),
        "GRBG" => Ok(BayerPattern::Grbg),
        "GBRG" => Ok(BayerPattern::Gbrg),
        _ => Err(PyValueError::new_err(format!(
            "bayer must be RGGB, BGGR, GRBG or GBRG, got {name:?}"
        ))),
    }
}

#[pymethods]
impl Detector {
    /// A detector of `family`'s marker of side `side_m` metres through `camera`. With `track`,
    /// each result carries the filtered pose (`filtered`), frames `1/fps` s apart unless
    /// `detect` is given their time. The family's options are those of `touchdown detect`:
    /// `mode` (day, night, auto), `night_hours` ("19-6"), `clock` ("HH:MM"), `delta_m`,
    /// `altitude_m` (the altitude hint), `ball_hsv` ("H0,H1,S,V"), `dot_hsv`
    /// (["red=H0,H1,S,V", ...]).
    #[new]
    #[pyo3(signature = (family, side_m, camera, track=false, fps=30.0, mode="auto", night_hours="19-6", clock=None, delta_m=1.0, altitude_m=None, ball_hsv=None, dot_hsv=Vec::new()))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        family: &str,
        side_m: f64,
        camera: &Camera,
        track: bool,
        fps: f64,
        mode: &str,
        night_hours: &str,
        clock: Option<&str>,
        delta_m: f64,
        altitude_m: Option<f64>,
        ball_hsv: Option<&str>,
        dot_hsv: Vec<String>,
    ) -> PyResult<Self> {
        let kind = Family::from_name(family).ok_or_else(|| {
            let names: Vec<&str> = Family::ALL.iter().map(|f| f.name()).collect();
            PyValueError::new_err(format!(
                "family must be one of {}, got {family:?}",
                names.join(", ")
            ))
        })?;
        for (name, value) in [("side_m", side_m), ("fps", fps), ("delta_m", delta_m)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(PyValueError::new_err(format!(
                    "{name} must be a positive number, got {value}"
                )));
            }
        }
        let night_hours = NightHours::parse(night_hours).ok_or_else(|| {
            PyValueError::new_err(format!(
                "night_hours must be START-END in hours (19-6) or HH:MM-HH:MM, two different times, got {night_hours:?}"
            ))
        })?;
        let clock = match clock {
            None => Clock::System,
            Some(text) => Clock::At(parse_clock(text).ok_or_else(|| {
                PyValueError::new_err(format!("clock must be a 24-hour time HH:MM, got {text:?}"))
            })?),
        };
        let ball_hsv = match ball_hsv {
            None => HsvRange::default(),
            Some(text) => HsvRange::parse(text).ok_or_else(|| {
                PyValueError::new_err(format!(
                    "ball_hsv must be H0,H1,S,V with hues in [0, 360] and S, V in [0, 1], got {text:?}"
                ))
            })?,
        };
        let dot_colours = DotColours::default()
            .with_overrides(dot_hsv.iter().map(String::as_str))
            .map_err(|text| {
                PyValueError::new_err(format!(
                    "dot_hsv must be COLOUR=H0,H1,S,V with COLOUR one of {}, hues in [0, 360] and S, V in [0, 1], got {text:?}",
                    dots::NAMES.join(", ")
                ))
            })?;
        let options = FamilyOptions {
            light: light_mode(mode)?,
            night_hours,
            clock,
            delta_m,
            ball_hsv,
            dot_colours,
        };
        let built = kind
            .build_with(side_m, &options)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let mut detector =
            RustDetector::new(built, camera.inner.clone(), DetectorParams::default())
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
        if let Some(alt) = altitude_m {
            if !(alt.is_finite() && alt > 0.0) {
                return Err(PyValueError::new_err(format!(
                    "altitude_m must be a positive number, got {alt}"
                )));
            }
            detector.set_altitude_hint(Some(alt));
        }
        Ok(Self {
            state: Mutex::new(DetectorState {
                pipeline: FramePipeline {
                    detector,
                    tracker: track.then(|| PoseTracker::new(TrackParams::default())),
                },
                frames: 0,
                fps,
                scratch: Vec::new(),
            }),
            frames: AtomicUsize::new(0),
        })
    }

    /// Detects the marker in `frame`: a `uint8` array H×W (gray, or a Bayer mosaic with
    /// `bayer="RGGB"` and the like) or H×W×3 (RGB, or BGR with `order="bgr"`). `timestamp_s`
    /// is the frame's time for the tracker (default: frames `1/fps` s apart). Raises
    /// `ValueError` for an array of the wrong dtype or shape, or of another size than the
    /// camera's; the tracker coasts through a frame of another size (or a gray one given to a
    /// colour family), as `touchdown detect` does through a frame it cannot read.
    #[pyo3(signature = (frame, timestamp_s=None, order="rgb", bayer=None))]
    fn detect(
        &self,
        py: Python<'_>,
        frame: &Bound<'_, PyAny>,
        timestamp_s: Option<f64>,
        order: &str,
        bayer: Option<&str>,
    ) -> PyResult<Detection> {
        let array: PyReadonlyArrayDyn<'_, u8> = frame
            .extract()
            .map_err(|_| PyValueError::new_err(describe_wrong_array(frame)))?;
        let shape = array.shape();
        let pixels = match (shape.len(), shape.get(2)) {
            (2, _) => match bayer {
                Some(name) => Pixels::Bayer(bayer_pattern(name)?),
                None => Pixels::Gray,
            },
            (3, Some(3)) => {
                if bayer.is_some() {
                    return Err(PyValueError::new_err(
                        "a Bayer mosaic is an H×W array, got H×W×3",
                    ));
                }
                Pixels::Rgb
            }
            _ => {
                return Err(PyValueError::new_err(format!(
                    "frame must be H×W (gray or Bayer) or H×W×3 (RGB or BGR) uint8, got shape {shape:?}"
                )))
            }
        };
        let bgr = match order {
            "rgb" => false,
            "bgr" => true,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "order must be rgb or bgr, got {order:?}"
                )))
            }
        };
        let mut guard = match self.state.try_lock() {
            Ok(guard) => guard,
            Err(TryLockError::WouldBlock) => {
                return Err(PyRuntimeError::new_err(
                    "this Detector is busy with a frame in another thread: a detector is used by one thread at a time (make one Detector per thread)",
                ))
            }
            // A panic inside a call (a bug, reported as a PanicException) leaves the state as
            // it was between two frames' steps; the detector goes on.
            Err(TryLockError::Poisoned(poisoned)) => poisoned.into_inner(),
        };
        let state = &mut *guard;
        let (height, width) = (shape[0], shape[1]);
        let time_s = timestamp_s.unwrap_or(state.frames as f64 / state.fps);
        if !time_s.is_finite() {
            return Err(PyValueError::new_err(format!(
                "timestamp_s must be finite, got {time_s}"
            )));
        }
        // The pixels read in place where each row is contiguous (a whole frame, or a crop of a
        // wider one); otherwise, and for BGR (reordered), copied into the scratch.
        let channels = if matches!(pixels, Pixels::Rgb) { 3 } else { 1 };
        let in_place = rows_in_place(&array, width, height, channels);
        let needs_copy = in_place.is_none() || bgr;
        if needs_copy {
            state.scratch.clear();
            state.scratch.reserve(width * height * channels);
            match array.as_slice() {
                Ok(data) => state.scratch.extend_from_slice(data),
                Err(_) => state.scratch.extend(array.as_array().iter().copied()),
            }
            if bgr && channels == 3 {
                for px in state.scratch.chunks_exact_mut(3) {
                    px.swap(0, 2);
                }
            }
        }
        let DetectorState {
            pipeline,
            scratch,
            frames,
            ..
        } = state;
        let (data, stride): (&[u8], usize) = match in_place {
            Some(rows) if !needs_copy => rows,
            _ => (scratch, width),
        };
        let index = *frames;
        let record = py.allow_threads(|| -> Result<DetectRecord, String> {
            let view = match pixels {
                Pixels::Gray => FrameView::Gray(
                    ImageView::from_slice(width, height, stride, data)
                        .map_err(|e| e.to_string())?,
                ),
                Pixels::Bayer(pattern) => FrameView::Bayer(
                    ImageView::from_slice(width, height, stride, data)
                        .map_err(|e| e.to_string())?,
                    pattern,
                ),
                Pixels::Rgb => {
                    let (rgb, _) = data.as_chunks::<3>();
                    let rgb: &[Rgb] = rgb;
                    FrameView::Rgb(
                        ImageView::from_slice(width, height, stride, rgb)
                            .map_err(|e| e.to_string())?,
                    )
                }
            };
            // A frame the detector refuses (another size than the camera's, gray for a colour
            // family) raises; the tracker has coasted through it, as `detect` does.
            let processed = pipeline.process(index, String::new(), time_s, Ok(view));
            match processed.result {
                Some(_) => Ok(processed.record),
                None => Err(processed.record.error.unwrap_or_default()),
            }
        });
        *frames += 1;
        self.frames.store(*frames, Ordering::Relaxed);
        record
            .map(|record| Detection { record })
            .map_err(PyValueError::new_err)
    }

    /// The frames given to `detect` so far.
    #[getter]
    fn frames(&self) -> usize {
        self.frames.load(Ordering::Relaxed)
    }
}

/// The array's pixels as one slice and its row stride in pixels, where each row is contiguous
/// (`channels` bytes a pixel, rows a positive whole number of pixels apart): a C-contiguous
/// frame, or a crop of a wider one. `None` for any other layout (copied instead).
fn rows_in_place<'a>(
    array: &'a PyReadonlyArrayDyn<'_, u8>,
    width: usize,
    height: usize,
    channels: usize,
) -> Option<(&'a [u8], usize)> {
    if let Ok(data) = array.as_slice() {
        return Some((data, width));
    }
    let strides = array.strides();
    let row = usize::try_from(*strides.first()?).ok()?;
    let pixel_ok = match channels {
        1 => strides.get(1) == Some(&1),
        _ => strides.get(1) == Some(&(channels as isize)) && strides.get(2) == Some(&1),
    };
    if !pixel_ok || height == 0 || width == 0 || row < width * channels || row % channels != 0 {
        return None;
    }
    let len = (height - 1) * row + width * channels;
    let view = array.as_array();
    // SAFETY: the array's element (r, c, k) lies at byte r·row + c·channels + k from its first
    // element (the strides just checked, all positive), so its elements all lie within `len`
    // bytes from there, in memory the array owns or borrows; the read-only borrow `array`
    // keeps it alive (and free of Rust writers) for the slice's lifetime.
    let data = unsafe { std::slice::from_raw_parts(view.as_ptr(), len) };
    Some((data, row / channels))
}

fn describe_wrong_array(frame: &Bound<'_, PyAny>) -> String {
    let dtype = frame
        .getattr("dtype")
        .and_then(|d| d.str().map(|s| s.to_string()))
        .unwrap_or_else(|_| "not an array".to_string());
    format!("frame must be a uint8 NumPy array (H×W or H×W×3), got {dtype}")
}

/// The names of the marker families.
#[pyfunction]
fn families() -> Vec<&'static str> {
    Family::ALL.iter().map(|f| f.name()).collect()
}

/// `family`'s marker as printed, a `px`×`px` uint8 gray array (`touchdown marker`).
#[pyfunction]
#[pyo3(signature = (family, px=512, side_m=1.0))]
fn marker<'py>(
    py: Python<'py>,
    family: &str,
    px: usize,
    side_m: f64,
) -> PyResult<Bound<'py, PyArray2<u8>>> {
    let kind = Family::from_name(family)
        .ok_or_else(|| PyValueError::new_err(format!("no family {family:?}")))?;
    if !(16..=8192).contains(&px) {
        return Err(PyValueError::new_err(format!(
            "px must be from 16 to 8192, got {px}"
        )));
    }
    let built = kind
        .build(side_m)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let texture = built.texture(px);
    let rows: Vec<Vec<u8>> = (0..texture.height())
        .map(|r| texture.view().row(r).to_vec())
        .collect();
    Ok(PyArray2::from_vec2(py, &rows)?)
}

#[pymodule]
fn _touchdown(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Camera>()?;
    m.add_class::<Detector>()?;
    m.add_class::<Detection>()?;
    m.add_class::<FilteredPose>()?;
    m.add_function(wrap_pyfunction!(families, m)?)?;
    m.add_function(wrap_pyfunction!(marker, m)?)?;
    m.add("CameraError", m.py().get_type::<CameraError>())?;
    Ok(())
}
