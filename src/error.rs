//! The top-level error: one variant per module error, and the exit status it maps to.

use std::path::PathBuf;

/// Any error touchdown reports to a user.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A camera file.
    #[error(transparent)]
    CameraFile(#[from] crate::io::CameraFileError),
    /// Camera parameters.
    #[error(transparent)]
    Camera(#[from] crate::geometry::CameraError),
    /// An image file.
    #[error(transparent)]
    Image(#[from] crate::image::ImageIoError),
    /// Marker parameters.
    #[error(transparent)]
    Marker(#[from] crate::markers::MarkerError),
    /// Detector parameters or frames.
    #[error(transparent)]
    Detect(#[from] crate::detector::DetectError),
    /// Scenario settings.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// Evaluation input.
    #[error(transparent)]
    Eval(#[from] crate::eval::EvalError),
    /// A chart could not be drawn or saved.
    #[error(transparent)]
    Plot(#[from] crate::eval::plots::PlotError),
    /// A report could not be written.
    #[error(transparent)]
    Report(#[from] crate::eval::report::ReportError),
    /// An attitude file.
    #[error(transparent)]
    Attitude(#[from] crate::tracking::attitude::AttitudeError),
    /// Camera calibration.
    #[error(transparent)]
    Calibration(#[from] crate::calibration::CalibrationError),
    /// A JSON-lines file.
    #[error(transparent)]
    Jsonl(#[from] crate::io::JsonlError),
    /// A file or folder that could not be written or read.
    #[error("{action} {path}: {source}")]
    Io {
        /// What was being done ("cannot write", "cannot create folder").
        action: &'static str,
        /// The path.
        path: PathBuf,
        /// The system error.
        source: std::io::Error,
    },
    /// A flag combination that makes no sense.
    #[error("{0}")]
    Usage(String),
}

impl Error {
    /// Wraps an I/O error with its path.
    pub fn io(action: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            action,
            path: path.into(),
            source,
        }
    }
}
