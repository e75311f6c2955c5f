//! Input and output: camera files, frame sources (image files, folders, video through ffmpeg)
//! and the JSON-lines records of the `detect` contract.

pub mod camera_yaml;

pub use camera_yaml::{read_camera, write_camera, CameraFileError};
