//! Target 5 (part): the attitude CSV (`--attitude`) through its parser and its lookups.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        let Ok(text) = std::str::from_utf8(data) else {
            return;
        };
        if let Ok(track) = touchdown::tracking::attitude::AttitudeTrack::parse(text, "fuzz.csv") {
            for t in [-1e300, -1.0, 0.0, 0.5, 1.0, 10.0, 1e300, f64::NAN] {
                if let Some((roll, pitch, yaw)) = track.at(t) {
                    assert!(roll.is_finite() && pitch.is_finite() && yaw.is_finite());
                }
            }
        }
    });
}
