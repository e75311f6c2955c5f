//! Camera files: ROS `camera_info` YAML and OpenCV FileStorage YAML, both read and written.
//!
//! ROS (what `camera_calibration` and touchdown write):
//! ```yaml
//! image_width: 640
//! image_height: 480
//! camera_name: downward
//! camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]}
//! distortion_model: plumb_bob          # or equidistant
//! distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}   # k1..k4 for equidistant
//! ```
//! OpenCV (`cv::FileStorage`, what `calibrateCamera` samples write): a `%YAML:1.0` header,
//! `camera_matrix` and `distortion_coefficients` as `!!opencv-matrix` with `rows`, `cols`, `dt`,
//! `data`, and `image_width`/`image_height`. Either format is recognised from its content.
//! OpenCV's 4-coefficient vector is k1 k2 p1 p2 (k3 = 0); its fisheye model is read when
//! `distortion_model: equidistant` or `fisheye` is given, and written with that key.
//!
//! Every error names the key at fault.

use std::path::{Path, PathBuf};

use yaml_rust2::{Yaml, YamlLoader};

use crate::geometry::{Camera, CameraError, Distortion};

/// Errors from reading or writing camera files.
#[derive(Debug, thiserror::Error)]
pub enum CameraFileError {
    /// The file could not be read or written.
    #[error("cannot read camera file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The system error.
        source: std::io::Error,
    },
    /// The file is not valid YAML.
    #[error("camera file {path} is not valid YAML: {message}")]
    Syntax {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// A key is missing.
    #[error("camera file {path}: missing {key}")]
    Missing {
        /// The file.
        path: PathBuf,
        /// The key.
        key: String,
    },
    /// A key has a value of the wrong shape or range.
    #[error("camera file {path}: {key} {problem}")]
    Bad {
        /// The file.
        path: PathBuf,
        /// The key.
        key: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The values are read but do not form a valid camera.
    #[error("camera file {path}: {source}")]
    Camera {
        /// The file.
        path: PathBuf,
        /// Which parameter is wrong.
        source: CameraError,
    },
}

/// Reads a camera from a ROS or OpenCV YAML file.
pub fn read_camera(path: &Path) -> Result<Camera, CameraFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| CameraFileError::Io {
        path: path.to_owned(),
        source,
    })?;
    parse_camera(&text, path)
}

/// Parses camera YAML text; `path` is only used in error messages.
pub fn parse_camera(text: &str, path: &Path) -> Result<Camera, CameraFileError> {
    // OpenCV writes the non-standard directive `%YAML:1.0`, which YAML parsers reject.
    let cleaned: String = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("%YAML"))
        .collect::<Vec<_>>()
        .join("\n");
    let docs = YamlLoader::load_from_str(&cleaned).map_err(|e| CameraFileError::Syntax {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    let doc = docs.into_iter().next().unwrap_or(Yaml::Null);
    if doc.as_hash().is_none() {
        return Err(CameraFileError::Bad {
            path: path.to_owned(),
            key: "document".into(),
            problem: "is not a mapping of keys".into(),
        });
    }
    let r = Reader { path, doc: &doc };
    let width = r.size(&["image_width", "width"])?;
    let height = r.size(&["image_height", "height"])?;
    let k = r.matrix("camera_matrix", Some((3, 3)))?;
    let d = r.matrix("distortion_coefficients", None)?;
    let model = match &doc["distortion_model"] {
        Yaml::String(s) => s.to_ascii_lowercase(),
        Yaml::BadValue | Yaml::Null => "plumb_bob".into(),
        _ => return Err(r.bad("distortion_model", "is not a string")),
    };
    let distortion = match model.as_str() {
        "plumb_bob" | "radtan" | "rational_polynomial" => {
            let extra_nonzero = d.len() > 5 && d[5..].iter().any(|&c| c != 0.0);
            match d.len() {
                _ if extra_nonzero => {
                    return Err(r.bad(
                        "distortion_coefficients",
                        "has non-zero coefficients beyond k1 k2 p1 p2 k3 (rational model), which touchdown does not support",
                    ))
                }
                0 => Distortion::None,
                4 => Distortion::PlumbBob { k1: d[0], k2: d[1], p1: d[2], p2: d[3], k3: 0.0 },
                n if n >= 5 => Distortion::PlumbBob { k1: d[0], k2: d[1], p1: d[2], p2: d[3], k3: d[4] },
                n => {
                    return Err(r.bad(
                        "distortion_coefficients",
                        &format!("has {n} values; plumb_bob needs 4 or 5 (k1 k2 p1 p2 [k3])"),
                    ))
                }
            }
        }
        "equidistant" | "fisheye" => match d.len() {
            4 => Distortion::Equidistant {
                k1: d[0],
                k2: d[1],
                k3: d[2],
                k4: d[3],
            },
            n => {
                return Err(r.bad(
                    "distortion_coefficients",
                    &format!("has {n} values; equidistant needs 4 (k1 k2 k3 k4)"),
                ))
            }
        },
        other => {
            return Err(r.bad(
                "distortion_model",
                &format!("is '{other}'; supported: plumb_bob, equidistant"),
            ))
        }
    };
    if d.iter().all(|&c| c == 0.0) && !matches!(distortion, Distortion::Equidistant { .. }) {
        // Keep the exact pinhole fast path.
        return build(path, width, height, &k, Distortion::None);
    }
    build(path, width, height, &k, distortion)
}

fn build(
    path: &Path,
    width: usize,
    height: usize,
    k: &[f64],
    distortion: Distortion,
) -> Result<Camera, CameraFileError> {
    if k[1] != 0.0 || k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0 {
        return Err(CameraFileError::Bad {
            path: path.to_owned(),
            key: "camera_matrix".into(),
            problem:
                "must be [fx 0 cx; 0 fy cy; 0 0 1] (skew and a scaled last row are not supported)"
                    .into(),
        });
    }
    Camera::new(width, height, k[0], k[4], k[2], k[5], distortion).map_err(|source| {
        CameraFileError::Camera {
            path: path.to_owned(),
            source,
        }
    })
}

struct Reader<'a> {
    path: &'a Path,
    doc: &'a Yaml,
}

impl Reader<'_> {
    fn missing(&self, key: &str) -> CameraFileError {
        CameraFileError::Missing {
            path: self.path.to_owned(),
            key: key.into(),
        }
    }

    fn bad(&self, key: &str, problem: &str) -> CameraFileError {
        CameraFileError::Bad {
            path: self.path.to_owned(),
            key: key.into(),
            problem: problem.into(),
        }
    }

    fn size(&self, keys: &[&str]) -> Result<usize, CameraFileError> {
        for key in keys {
            match &self.doc[*key] {
                Yaml::BadValue => continue,
                Yaml::Integer(i) if *i > 0 => return Ok(*i as usize),
                Yaml::Integer(_) => return Err(self.bad(key, "must be a positive integer")),
                _ => return Err(self.bad(key, "must be an integer")),
            }
        }
        Err(self.missing(keys[0]))
    }

    /// A matrix as `{rows, cols, data}` (ROS or OpenCV), or a bare list.
    fn matrix(
        &self,
        key: &str,
        shape: Option<(usize, usize)>,
    ) -> Result<Vec<f64>, CameraFileError> {
        let node = &self.doc[key];
        let (data, rows, cols) = match node {
            Yaml::BadValue | Yaml::Null => return Err(self.missing(key)),
            Yaml::Array(_) => (node, None, None),
            Yaml::Hash(_) => {
                let dim = |k: &str| match &node[k] {
                    Yaml::Integer(i) if *i >= 0 => Ok(Some(*i as usize)),
                    Yaml::BadValue => Ok(None),
                    _ => Err(self.bad(&format!("{key}.{k}"), "must be a non-negative integer")),
                };
                let data = &node["data"];
                if matches!(data, Yaml::BadValue) {
                    return Err(self.missing(&format!("{key}.data")));
                }
                (data, dim("rows")?, dim("cols")?)
            }
            _ => return Err(self.bad(key, "must be a matrix {rows, cols, data} or a list")),
        };
        let Yaml::Array(items) = data else {
            return Err(self.bad(&format!("{key}.data"), "must be a list of numbers"));
        };
        let mut values = Vec::with_capacity(items.len());
        for item in items {
            let v = match item {
                Yaml::Real(_) => item.as_f64(),
                Yaml::Integer(i) => Some(*i as f64),
                _ => None,
            };
            match v {
                Some(v) if v.is_finite() => values.push(v),
                _ => return Err(self.bad(&format!("{key}.data"), "must hold finite numbers only")),
            }
        }
        if let (Some(r), Some(c)) = (rows, cols) {
            if r * c != values.len() {
                return Err(self.bad(
                    key,
                    &format!("declares {r}x{c} but holds {} values", values.len()),
                ));
            }
        }
        if let Some((r, c)) = shape {
            let declared_ok = rows.is_none_or(|x| x == r) && cols.is_none_or(|x| x == c);
            if !declared_ok || values.len() != r * c {
                return Err(self.bad(
                    key,
                    &format!("must be {r}x{c}, got {} values", values.len()),
                ));
            }
        }
        Ok(values)
    }
}

fn list(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|v| format!("{v:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// The ROS `camera_info` YAML text of a camera.
pub fn camera_to_ros_yaml(camera: &Camera, name: &str) -> String {
    let (fx, fy, cx, cy) = (camera.fx(), camera.fy(), camera.cx(), camera.cy());
    let d = camera.distortion().coefficients();
    format!(
        "image_width: {}\nimage_height: {}\ncamera_name: {}\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: {}\n\
distortion_model: {}\ndistortion_coefficients:\n  rows: 1\n  cols: {}\n  data: {}\n\
rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]\n\
projection_matrix:\n  rows: 3\n  cols: 4\n  data: {}\n",
        camera.width(),
        camera.height(),
        name,
        list(&[fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0]),
        camera.distortion().model_name(),
        d.len(),
        list(&d),
        list(&[fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]),
    )
}

/// Writes a camera as ROS `camera_info` YAML.
pub fn write_camera(path: &Path, camera: &Camera, name: &str) -> Result<(), CameraFileError> {
    std::fs::write(path, camera_to_ros_yaml(camera, name)).map_err(|source| CameraFileError::Io {
        path: path.to_owned(),
        source,
    })
}

/// An `!!opencv-matrix` block of doubles.
fn opencv_matrix(name: &str, rows: usize, cols: usize, values: &[f64]) -> String {
    // C's %.16e (5.3288275506286391e+02), which every FileStorage reader parses.
    let items: Vec<String> = values
        .iter()
        .map(|v| {
            let t = format!("{v:.16e}");
            match t.split_once('e') {
                Some((m, e)) if !e.starts_with('-') => format!("{m}e+{e:0>2}"),
                Some((m, e)) => format!("{m}e-{:0>2}", &e[1..]),
                None => t,
            }
        })
        .collect();
    format!(
        "{name}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [ {} ]\n",
        items.join(", ")
    )
}

/// The OpenCV FileStorage YAML text of a camera (what `calibrateCamera` samples write and
/// `cv::FileStorage` reads). A fisheye lens adds `distortion_model: equidistant`, which OpenCV
/// ignores and touchdown reads back.
pub fn camera_to_opencv_yaml(camera: &Camera) -> String {
    let (fx, fy, cx, cy) = (camera.fx(), camera.fy(), camera.cx(), camera.cy());
    let d = camera.distortion().coefficients();
    let mut out = format!(
        "%YAML:1.0\n---\nimage_width: {}\nimage_height: {}\n",
        camera.width(),
        camera.height()
    );
    out += &opencv_matrix(
        "camera_matrix",
        3,
        3,
        &[fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
    );
    if let Distortion::Equidistant { .. } = camera.distortion() {
        out += "distortion_model: equidistant\n";
    }
    out += &opencv_matrix("distortion_coefficients", d.len(), 1, &d);
    out
}

/// Writes a camera as OpenCV FileStorage YAML.
pub fn write_camera_opencv(path: &Path, camera: &Camera) -> Result<(), CameraFileError> {
    std::fs::write(path, camera_to_opencv_yaml(camera)).map_err(|source| CameraFileError::Io {
        path: path.to_owned(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const OPENCV: &str = "%YAML:1.0
---
calibration_time: \"Sat 12 Dec\"
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 5.3591573396163199e+02, 0., 3.4228315473308373e+02, 0.,
       5.3591573396163199e+02, 2.3557082909788173e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -2.6637260909660682e-01, -3.8588898922304653e-02,
       1.7831947042852964e-03, -2.8122100441115472e-04,
       2.3839153080878486e-01 ]
";

    fn parse(text: &str) -> Result<Camera, CameraFileError> {
        parse_camera(text, Path::new("cam.yaml"))
    }

    #[test]
    fn reads_opencv_file_storage() {
        let cam = parse(OPENCV).unwrap();
        assert_eq!((cam.width(), cam.height()), (640, 480));
        assert!((cam.fx() - 535.915_733_961_632).abs() < 1e-9);
        assert!((cam.cy() - 235.570_829_097_881_7).abs() < 1e-9);
        match *cam.distortion() {
            Distortion::PlumbBob { k1, k3, .. } => {
                assert!((k1 + 0.266_372_609_096_606_8).abs() < 1e-12);
                assert!((k3 - 0.238_391_530_808_784_9).abs() < 1e-12);
            }
            ref d => panic!("{d:?}"),
        }
    }

    #[test]
    fn ros_round_trip_both_models() {
        for d in [
            Distortion::PlumbBob {
                k1: -0.1,
                k2: 0.01,
                p1: 0.001,
                p2: -0.002,
                k3: 0.0005,
            },
            Distortion::Equidistant {
                k1: 0.1,
                k2: -0.01,
                k3: 0.002,
                k4: -0.0001,
            },
        ] {
            let cam = Camera::new(1280, 720, 600.5, 601.25, 640.1, 359.7, d).unwrap();
            let back = parse(&camera_to_ros_yaml(&cam, "test")).unwrap();
            assert_eq!(back, cam);
        }
    }

    fn error_of(text: &str) -> String {
        parse(text).unwrap_err().to_string()
    }

    const GOOD_K: &str =
        "camera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}";

    #[test]
    fn bad_files_name_the_key() {
        let e =
            error_of("image_width: 640\nimage_height: 480\ndistortion_coefficients: [0,0,0,0,0]\n");
        assert!(e.contains("missing camera_matrix"), "{e}");
        let e = error_of("image_height: 480\ncamera_matrix: [1]\n");
        assert!(e.contains("missing image_width"), "{e}");
        let e = error_of(
            "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 2, cols: 2, data: [1, 0, 0, 1]}\ndistortion_coefficients: []\n",
        );
        assert!(e.contains("camera_matrix must be 3x3"), "{e}");
        let e = error_of(
            "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [-5, 0, 320, 0, 500, 240, 0, 0, 1]}\ndistortion_coefficients: []\n",
        );
        assert!(e.contains("fx"), "{e}");
        let e = error_of(&format!(
            "image_width: 640\nimage_height: 480\n{GOOD_K}\ndistortion_coefficients: [.nan, 0, 0, 0, 0]\n"
        ));
        assert!(
            e.contains("distortion_coefficients.data must hold finite numbers"),
            "{e}"
        );
        let e = error_of(&format!(
            "image_width: 640\nimage_height: 480\n{GOOD_K}\ndistortion_model: equidistant\ndistortion_coefficients: [0, 0, 0, 0, 0]\n"
        ));
        assert!(e.contains("equidistant needs 4"), "{e}");
        let e = error_of(&format!("image_width: 640\nimage_height: 480\n{GOOD_K}\n"));
        assert!(e.contains("missing distortion_coefficients"), "{e}");
        let e = error_of("image_width: [unclosed\n");
        assert!(e.contains("not valid YAML"), "{e}");
        let e = error_of("just a string");
        assert!(e.contains("mapping"), "{e}");
        assert!(read_camera(Path::new("/nonexistent/cam.yaml")).is_err());
    }

    #[test]
    fn opencv_file_round_trips_both_models() {
        let path = Path::new("cam.yaml");
        for distortion in [
            Distortion::PlumbBob {
                k1: -0.28,
                k2: 0.06,
                p1: 0.001,
                p2: -1e-4,
                k3: 0.09,
            },
            Distortion::Equidistant {
                k1: 0.01,
                k2: -0.002,
                k3: 3e-4,
                k4: -1e-5,
            },
        ] {
            let cam =
                Camera::new(640, 480, 532.9, 533.0, 342.2, 234.2, distortion).expect("camera");
            let text = camera_to_opencv_yaml(&cam);
            assert!(text.starts_with("%YAML:1.0"));
            let back = parse_camera(&text, path).expect("parses");
            assert_eq!(back, cam);
        }
    }
}
