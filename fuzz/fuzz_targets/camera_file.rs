//! Target 3: a camera file's bytes (ROS camera_info YAML or OpenCV FileStorage, aliases and
//! huge declared sizes included) through the parser: an error or a usable camera, no panic.
use std::path::Path;

fn main() {
    afl::fuzz!(|data: &[u8]| {
        let Ok(text) = std::str::from_utf8(data) else {
            return;
        };
        if let Ok(camera) = touchdown::io::camera_yaml::parse_camera(text, Path::new("fuzz.yaml")) {
            // A camera that parsed is one the detector can use: its centre projects.
            let centre = nalgebra::Vector3::new(0.0, 0.0, 1.0);
            let _ = camera.project(&centre);
            assert!(camera.width() > 0 && camera.height() > 0);
        }
    });
}
