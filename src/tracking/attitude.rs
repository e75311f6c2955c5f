//! The vehicle's attitude from outside the camera — the autopilot's ATTITUDE over MAVLink, or
//! a recorded file for replays — and what it adds to the vision pose:
//!
//! - the target in a level frame: R_ned_from_body(roll, pitch, yaw)·(target in body axes),
//!   i.e. north/east/down metres from the vehicle to the marker, independent of how the vehicle
//!   is tilted;
//! - paper 004's use of vision against gyro drift: the heading the camera measures relative to
//!   the marker is compared with the autopilot's yaw, and a one-state Kalman filter follows
//!   their difference (the marker's heading in the autopilot's frame plus the yaw drift). When
//!   the autopilot's yaw drifts, this offset moves with it; the corrected yaw is
//!   autopilot yaw − offset, the vehicle's heading relative to the marker.

use std::path::Path;

use nalgebra::Vector3;

use crate::geometry::rotation_from_rpy as ned_from_body;

/// A bad attitude file.
#[derive(Debug, thiserror::Error)]
pub enum AttitudeError {
    /// The file could not be read.
    #[error("cannot read attitude file {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// A line or the whole file is malformed.
    #[error("{0}")]
    Format(String),
}

/// An attitude sample, radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeSample {
    /// Seconds on the frames' clock.
    pub time_s: f64,
    /// Roll, pitch, yaw (Z-Y-X), radians.
    pub rpy: (f64, f64, f64),
}

/// A recorded attitude track: CSV lines `time_s,roll_deg,pitch_deg,yaw_deg` (a header line and
/// `#` comments are skipped), sorted by time.
#[derive(Clone, Debug, PartialEq)]
pub struct AttitudeTrack {
    samples: Vec<AttitudeSample>,
}

/// `a` wrapped into [−π, π).
pub fn wrap_angle(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

impl AttitudeTrack {
    /// Parses the CSV text; `name` is used in errors.
    pub fn parse(text: &str, name: &str) -> Result<Self, AttitudeError> {
        let mut samples = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            let values: Option<Vec<f64>> = fields.iter().map(|f| f.parse::<f64>().ok()).collect();
            match values {
                Some(v) if v.len() == 4 && v.iter().all(|x| x.is_finite()) => {
                    samples.push(AttitudeSample {
                        time_s: v[0],
                        rpy: (v[1].to_radians(), v[2].to_radians(), v[3].to_radians()),
                    });
                }
                // A header line.
                None if samples.is_empty() && n == 0 => {}
                _ => {
                    return Err(AttitudeError::Format(format!(
                        "{name}:{}: expected time_s,roll_deg,pitch_deg,yaw_deg, got `{line}`",
                        n + 1
                    )))
                }
            }
        }
        if samples.is_empty() {
            return Err(AttitudeError::Format(format!(
                "{name}: no attitude samples"
            )));
        }
        if samples.windows(2).any(|w| !(w[1].time_s > w[0].time_s)) {
            return Err(AttitudeError::Format(format!(
                "{name}: times must increase"
            )));
        }
        Ok(Self { samples })
    }

    /// Reads a file.
    pub fn read(path: &Path) -> Result<Self, AttitudeError> {
        let text = std::fs::read_to_string(path).map_err(|source| AttitudeError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// The attitude at `time_s`, interpolated (yaw the short way round); `None` outside the
    /// recorded span.
    pub fn at(&self, time_s: f64) -> Option<(f64, f64, f64)> {
        let s = &self.samples;
        let i = s.partition_point(|a| a.time_s <= time_s);
        if i == 0 {
            return (s[0].time_s == time_s).then_some(s[0].rpy);
        }
        if i == s.len() {
            return (s[i - 1].time_s == time_s).then_some(s[i - 1].rpy);
        }
        let (a, b) = (s[i - 1], s[i]);
        let f = (time_s - a.time_s) / (b.time_s - a.time_s);
        let lerp = |x: f64, y: f64| x + (y - x) * f;
        Some((
            lerp(a.rpy.0, b.rpy.0),
            lerp(a.rpy.1, b.rpy.1),
            wrap_angle(a.rpy.2 + wrap_angle(b.rpy.2 - a.rpy.2) * f),
        ))
    }
}

/// The target in the level frame: north, east, down metres from the vehicle to the marker.
pub fn target_level_ned(target_body: &Vector3<f64>, rpy: (f64, f64, f64)) -> Vector3<f64> {
    ned_from_body(rpy.0, rpy.1, rpy.2) * target_body
}

/// Paper 004's yaw correction: a one-state Kalman filter on (autopilot yaw − vision yaw).
#[derive(Clone, Debug)]
pub struct YawOffsetFilter {
    state: Option<(f64, f64)>,
    /// Random-walk variance of the offset per second (gyro drift), rad²/s.
    pub drift_var_per_s: f64,
    /// Variance of one vision heading, rad².
    pub vision_var: f64,
    /// A vision heading further than this many standard deviations from the offset is an
    /// outlier (a view whose planar pose took the wrong one of its two solutions) and skipped;
    /// [`YAW_GATE_RESET`] in a row start the filter again from the newest.
    pub gate_sigmas: f64,
    last_time_s: Option<f64>,
    rejected: u32,
}

/// Vision headings rejected in a row after which the offset filter starts again from the
/// newest (the offset itself moved: the marker was turned).
pub const YAW_GATE_RESET: u32 = 10;

impl Default for YawOffsetFilter {
    fn default() -> Self {
        Self {
            state: None,
            drift_var_per_s: (0.2f64.to_radians()).powi(2),
            vision_var: (1.0f64.to_radians()).powi(2),
            gate_sigmas: 5.0,
            last_time_s: None,
            rejected: 0,
        }
    }
}

impl YawOffsetFilter {
    /// Folds in one frame's vision yaw and autopilot yaw (radians); returns the offset.
    pub fn step(&mut self, time_s: f64, vision_yaw: f64, autopilot_yaw: f64) -> Option<f64> {
        if !(vision_yaw.is_finite() && autopilot_yaw.is_finite() && time_s.is_finite()) {
            return self.offset();
        }
        let z = wrap_angle(autopilot_yaw - vision_yaw);
        let dt = self
            .last_time_s
            .map_or(0.0, |t| (time_s - t).clamp(0.0, 10.0));
        self.last_time_s = Some(time_s);
        let (x, p) = match self.state {
            None => (z, self.vision_var),
            Some((x, p)) => {
                let p = p + self.drift_var_per_s * dt;
                let innovation = wrap_angle(z - x);
                if innovation.abs() > self.gate_sigmas * (p + self.vision_var).sqrt() {
                    self.rejected += 1;
                    if self.rejected < YAW_GATE_RESET {
                        self.state = Some((x, p));
                        return Some(x);
                    }
                    // The offset itself moved: start again from this heading.
                    self.rejected = 0;
                    self.state = Some((z, self.vision_var));
                    return Some(z);
                }
                self.rejected = 0;
                let k = p / (p + self.vision_var);
                (wrap_angle(x + k * innovation), (1.0 - k) * p)
            }
        };
        self.state = Some((x, p));
        Some(x)
    }

    /// The current offset, radians.
    pub fn offset(&self) -> Option<f64> {
        self.state.map(|(x, _)| x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_csv_track_interpolates_and_rejects_bad_lines() {
        let t = AttitudeTrack::parse(
            "time_s,roll_deg,pitch_deg,yaw_deg\n0,0,0,170\n1,10,-4,-170\n# end\n",
            "att.csv",
        )
        .expect("parses");
        let (r, p, y) = t.at(0.5).expect("inside");
        assert!((r - 5f64.to_radians()).abs() < 1e-12 && (p + 2f64.to_radians()).abs() < 1e-12);
        // 170° → −170° the short way: through 180°.
        assert!((y.abs() - std::f64::consts::PI).abs() < 1e-9, "{y}");
        assert!(t.at(1.5).is_none() && t.at(-0.1).is_none());
        assert!(AttitudeTrack::parse("0,1,2\n", "x").is_err());
        assert!(AttitudeTrack::parse("0,1,2,3\n0,1,2,3\n", "x").is_err());
        assert!(AttitudeTrack::parse("0,nan,2,3\n", "x").is_err());
        assert!(AttitudeTrack::parse("", "x").is_err());
    }

    #[test]
    fn the_yaw_offset_follows_a_drifting_gyro() {
        let mut f = YawOffsetFilter::default();
        let mut rng = crate::random::SplitMix64::new(2);
        let mut last = 0.0;
        for i in 0..600 {
            let t = i as f64 / 30.0;
            let vision = 0.3 * (0.5 * t).sin();
            // The marker faces 40° in the autopilot's frame; its gyro drifts 1°/s... for 20 s.
            let drift = (t).to_radians();
            let autopilot = vision + 40f64.to_radians() + drift;
            let noisy_vision = vision + rng.gaussian() * 1f64.to_radians();
            last = f.step(t, noisy_vision, autopilot).expect("offset");
        }
        let want = 40f64.to_radians() + 20f64.to_radians();
        assert!(
            (last - want).abs() < 1.5f64.to_radians(),
            "{} vs {}",
            last.to_degrees(),
            want.to_degrees()
        );
    }

    #[test]
    fn a_wild_vision_heading_is_skipped_and_a_lasting_change_taken() {
        let mut f = YawOffsetFilter::default();
        for i in 0..100 {
            f.step(i as f64 * 0.1, 0.0, 0.5);
        }
        // One heading 25° off (the wrong planar solution): the offset stays.
        let after = f.step(10.0, 25f64.to_radians(), 0.5).expect("offset");
        assert!((after - 0.5).abs() < 1e-3, "{after}");
        // The marker turned by 30° for good: taken after YAW_GATE_RESET headings.
        let mut last = after;
        for i in 0..YAW_GATE_RESET {
            last = f
                .step(10.1 + 0.1 * i as f64, -30f64.to_radians(), 0.5)
                .expect("offset");
        }
        assert!((last - (0.5 + 30f64.to_radians())).abs() < 1e-6, "{last}");
    }

    #[test]
    fn the_level_frame_undoes_the_vehicle_tilt() {
        // Nose down 10°, the marker straight below the vehicle: in body axes it is ahead and
        // down; in the level frame straight down.
        let pitch = -10f64.to_radians();
        let below = Vector3::new(0.0, 0.0, 5.0);
        let body = ned_from_body(0.0, pitch, 0.0).inverse() * below;
        let level = target_level_ned(&body, (0.0, pitch, 0.0));
        assert!((level - below).norm() < 1e-12);
    }
}
