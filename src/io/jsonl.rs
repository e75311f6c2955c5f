//! JSON-lines records: the `detect` contract's per-frame output and the renderer's ground truth.
//!
//! Contract fields (other programs rely on them; fields are added, never changed):
//! `frame`, `source`, `detected`, `center_px` [u, v], `direction_deg`, `rvec`, `tvec`,
//! `reproj_err_px`, `elapsed_ms`, and with `--track` `filtered` {`valid`, `confirmed`, `tvec`, `rvec`,
//! `velocity_mps`}. A frame that could not be read has `detected: false` and `error`.
//! Non-finite numbers are written as null.

use std::io::BufRead;
use std::path::{Path, PathBuf};

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::detector::FrameResult;
use crate::geometry::MarkerToCamera;
use crate::markers::{NoteValue, Notes};
use crate::sim::FrameTruth;
use crate::tracking::TrackEstimate;

/// `[u, v]` or null.
pub type Px = Option<[f64; 2]>;
/// `[x, y, z]` or null.
pub type Vec3 = Option<[f64; 3]>;

/// A finite 2-vector as an array.
pub fn px(v: Option<Vector2<f64>>) -> Px {
    v.filter(|v| v.iter().all(|x| x.is_finite()))
        .map(|v| [v.x, v.y])
}

/// A finite 3-vector as an array.
pub fn vec3(v: Option<Vector3<f64>>) -> Vec3 {
    v.filter(|v| v.iter().all(|x| x.is_finite()))
        .map(|v| [v.x, v.y, v.z])
}

/// A finite number, or null.
pub fn finite(x: Option<f64>) -> Option<f64> {
    x.filter(|x| x.is_finite())
}

/// The filtered state written with `--track`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FilteredRecord {
    /// False before the first detection and when the last accepted measurement is stale.
    pub valid: bool,
    /// Whether the track is confirmed: enough consistent measurements since it started or was
    /// taken up again after a gap (`touchdown run` sends only confirmed tracks).
    #[serde(default)]
    pub confirmed: bool,
    /// Filtered translation, metres.
    pub tvec: Vec3,
    /// Filtered Rodrigues vector.
    pub rvec: Vec3,
    /// Rate of change of `tvec`, m/s.
    pub velocity_mps: Vec3,
}

fn unknown_elapsed() -> f64 {
    f64::NAN
}

/// One line of `touchdown detect` output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectRecord {
    /// 0-based frame index over all inputs.
    pub frame: usize,
    /// Where the frame came from (read back: empty where a line lacks it).
    #[serde(default)]
    pub source: String,
    /// Whether the marker was found.
    pub detected: bool,
    /// Image of the marker origin, pixels.
    pub center_px: Px,
    /// Direction of the marker's +x axis in the image, degrees in [0, 360).
    pub direction_deg: Option<f64>,
    /// Rodrigues vector of R in X_cam = R·X_marker + t.
    pub rvec: Vec3,
    /// t in metres.
    pub tvec: Vec3,
    /// RMS reprojection error of the pose, pixels.
    pub reproj_err_px: Option<f64>,
    /// Processing time of this frame, decoding excluded, milliseconds. Read back from a line
    /// without it (another system's output in the contract's fields: only `frame` and
    /// `detected` are required), NaN: not known, and not scored.
    #[serde(default = "unknown_elapsed")]
    pub elapsed_ms: f64,
    /// The keypoints the pose was solved from, pixels, in the family's keypoint order
    /// (for `square`: the black square's top-left, top-right, bottom-right, bottom-left corner).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub keypoints_px: Option<Vec<[f64; 2]>>,
    /// With `--track`: the filtered pose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub filtered: Option<FilteredRecord>,
    /// The family's notes on the frame, each its own field of the line
    /// ([`crate::markers::MarkerFamily::notes`]): `helipad` writes `altitude_phase`, `light` and
    /// `pose_method`, `concentric` writes `marker_level` (`outer`, `inner` or `both`).
    #[serde(flatten)]
    pub notes: NoteFields,
    /// Why the frame could not be processed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// A family's notes as the fields of an output line, in the family's order (read back from a
/// file: every field the contract does not name).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NoteFields(pub Vec<(String, serde_json::Value)>);

impl NoteFields {
    /// The value of the note `key`.
    pub fn get(&self, key: &str) -> Option<&serde_json::Value> {
        self.0.iter().find(|(k, _)| k == key).map(|(_, v)| v)
    }
}

impl From<&Notes> for NoteFields {
    fn from(notes: &Notes) -> Self {
        Self(
            notes
                .iter()
                .map(|(k, v)| {
                    let v = match v {
                        NoteValue::Text(t) => serde_json::Value::from(t),
                        NoteValue::Number(x) => serde_json::Number::from_f64(x)
                            .map_or(serde_json::Value::Null, serde_json::Value::Number),
                        NoteValue::Flag(b) => serde_json::Value::Bool(b),
                    };
                    (k.to_string(), v)
                })
                .collect(),
        )
    }
}

impl Serialize for NoteFields {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

impl<'de> Deserialize<'de> for NoteFields {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Fields;
        impl<'de> serde::de::Visitor<'de> for Fields {
            type Value = NoteFields;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a map of notes")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<NoteFields, A::Error> {
                let mut out = Vec::new();
                while let Some(entry) = map.next_entry::<String, serde_json::Value>()? {
                    out.push(entry);
                }
                Ok(NoteFields(out))
            }
        }
        d.deserialize_map(Fields)
    }
}

/// One line of `gt.jsonl` written by `touchdown sim`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GtRecord {
    /// Frame index.
    pub frame: usize,
    /// Frame file name.
    pub source: String,
    /// Timestamp, seconds.
    pub time_s: f64,
    /// Origin in the image and at least 60% of the marker visible.
    pub detected: bool,
    /// Projection of the marker origin (null when behind the camera).
    pub center_px: Px,
    /// True direction, degrees.
    pub direction_deg: Option<f64>,
    /// True rotation (null when the marker is absent from the scene).
    pub rvec: Vec3,
    /// True translation, metres.
    pub tvec: Vec3,
    /// Mean diagonal of the projected marker square, pixels.
    pub marker_diag_px: f64,
    /// Fraction of the marker square inside the image.
    pub visible_fraction: f64,
}

impl FilteredRecord {
    /// The record of a tracker estimate; not valid before the first detection.
    pub fn from_estimate(estimate: Option<&TrackEstimate>) -> Self {
        match estimate {
            Some(e) => Self {
                valid: e.valid,
                confirmed: e.confirmed,
                tvec: vec3(Some(e.marker_to_camera.translation)),
                rvec: vec3(Some(e.marker_to_camera.rvec())),
                velocity_mps: vec3(Some(e.velocity_mps)),
            },
            None => Self {
                valid: false,
                confirmed: false,
                tvec: None,
                rvec: None,
                velocity_mps: None,
            },
        }
    }
}

impl DetectRecord {
    /// The record of a processed frame.
    pub fn from_result(
        frame: usize,
        source: String,
        result: &FrameResult,
        filtered: Option<FilteredRecord>,
    ) -> Self {
        let det = result.detection.as_ref();
        let pose = det.map(|d| d.estimate.marker_to_camera);
        Self {
            frame,
            source,
            detected: det.is_some(),
            center_px: px(det.map(|d| d.center_px)),
            direction_deg: finite(det.map(|d| d.direction_deg)),
            rvec: vec3(pose.map(|p| p.rvec())),
            tvec: vec3(pose.map(|p| p.translation)),
            reproj_err_px: finite(det.map(|d| d.estimate.reproj_err_px)),
            elapsed_ms: result.timings.total_ms,
            keypoints_px: det.map(|d| {
                d.keypoints
                    .iter()
                    .map(|c| [c.image_px.x, c.image_px.y])
                    .collect()
            }),
            filtered,
            notes: NoteFields::from(&result.notes),
            error: None,
        }
    }

    /// The record of a frame that was read but not processed (a repeated frame of a frozen
    /// camera): nothing detected, no error.
    pub fn skipped(frame: usize, source: String, filtered: Option<FilteredRecord>) -> Self {
        Self {
            error: None,
            ..Self::failed(frame, source, String::new(), filtered)
        }
    }

    /// The record of a frame that could not be read or processed.
    pub fn failed(
        frame: usize,
        source: String,
        error: String,
        filtered: Option<FilteredRecord>,
    ) -> Self {
        Self {
            frame,
            source,
            detected: false,
            center_px: None,
            direction_deg: None,
            rvec: None,
            tvec: None,
            reproj_err_px: None,
            elapsed_ms: 0.0,
            keypoints_px: None,
            filtered,
            notes: NoteFields::default(),
            error: Some(error),
        }
    }
}

impl GtRecord {
    /// The truth of one rendered frame; `pose` is `None` when the scene has no marker.
    pub fn new(
        frame: usize,
        source: String,
        time_s: f64,
        truth: &FrameTruth,
        pose: Option<&MarkerToCamera>,
    ) -> Self {
        let present = pose.is_some();
        Self {
            frame,
            source,
            time_s,
            detected: present && truth.detected,
            center_px: if present { px(truth.center_px) } else { None },
            direction_deg: if present {
                finite(truth.direction_deg)
            } else {
                None
            },
            rvec: vec3(pose.map(|p| p.rvec())),
            tvec: vec3(pose.map(|p| p.translation)),
            marker_diag_px: if present { truth.marker_diag_px } else { 0.0 },
            visible_fraction: if present { truth.visible_fraction } else { 0.0 },
        }
    }
}

/// Errors reading JSON lines.
#[derive(Debug, thiserror::Error)]
pub enum JsonlError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// System error.
        source: std::io::Error,
    },
    /// A line is not a valid record.
    #[error("{path} line {line}: {message}")]
    Parse {
        /// File.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What the parser said.
        message: String,
    },
}

/// Reads every non-empty line of a JSON-lines file as `T`.
pub fn read_jsonl<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Vec<T>, JsonlError> {
    let file = std::fs::File::open(path).map_err(|source| JsonlError::Io {
        path: path.to_owned(),
        source,
    })?;
    let mut out = Vec::new();
    for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|source| JsonlError::Io {
            path: path.to_owned(),
            source,
        })?;
        if line.trim().is_empty() {
            continue;
        }
        out.push(serde_json::from_str(&line).map_err(|e| JsonlError::Parse {
            path: path.to_owned(),
            line: i + 1,
            message: e.to_string(),
        })?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn record_round_trips_and_omits_optional_fields() {
        let r = DetectRecord {
            frame: 3,
            source: "a.png".into(),
            detected: true,
            center_px: px(Some(Vector2::new(1.5, 2.0))),
            direction_deg: Some(90.0),
            rvec: vec3(Some(Vector3::new(0.1, 0.2, 0.3))),
            tvec: vec3(Some(Vector3::new(0.0, 0.0, f64::NAN))),
            reproj_err_px: finite(Some(0.2)),
            elapsed_ms: 1.25,
            keypoints_px: None,
            filtered: None,
            notes: NoteFields(vec![
                ("light".into(), serde_json::Value::from("day")),
                ("altitude_phase".into(), serde_json::Value::from("hovering")),
            ]),
            error: None,
        };
        let s = serde_json::to_string(&r).unwrap();
        assert!(
            s.contains("\"tvec\":null") && !s.contains("filtered") && !s.contains("error"),
            "{s}"
        );
        // The notes are fields of the line, in the family's order.
        assert!(
            s.ends_with(r#""light":"day","altitude_phase":"hovering"}"#),
            "{s}"
        );
        let back: DetectRecord = serde_json::from_str(&s).unwrap();
        assert_eq!(back, r);
    }

    #[test]
    fn bad_lines_name_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.jsonl");
        std::fs::write(&p, "{\"frame\":0}\n\nnot json\n").unwrap();
        let e = read_jsonl::<serde_json::Value>(&p).unwrap_err().to_string();
        assert!(e.contains("line 3"), "{e}");
    }
}
