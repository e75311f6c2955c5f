//! Input and output: camera files, frame sources (image files, folders, video through ffmpeg)
//! and the JSON-lines records of the `detect` contract; the latest-frame mailbox of `run`.

pub mod camera_yaml;
pub mod frames;
pub mod jsonl;
pub mod latest;

pub use camera_yaml::{read_camera, write_camera, write_camera_opencv, CameraFileError};
pub use frames::{Frame, FrameError, FrameReader};
pub use jsonl::{DetectRecord, FilteredRecord, GtRecord, JsonlError};
