//! Pose filtering over time, shared by every family.
//!
//! [`PoseTracker`] is a constant-velocity Kalman filter over the 12 states of paper 000
//! (section 4.3): the marker's position in the camera and its rate, and the marker's attitude
//! and its rate. Attitude is handled in error-state form: the filter keeps a reference rotation
//! and estimates a small rotation vector θ on top of it (left perturbation, R = exp([θ]×)·R_ref,
//! the same tangent space as [`crate::pose::PoseEstimate::covariance`]); after every step θ is
//! folded into the reference. With the constant-velocity model, per-axis white acceleration
//! noise and per-axis measurement noise, the 12-state filter splits exactly into six
//! independent 2-state filters (value, rate), which is how it is computed. The position's
//! acceleration noise includes the camera's angular acceleration times the range: when the
//! vehicle rolls, the marker swings sideways in camera axes by that much.
//!
//! Position and rotation are gated apart (Mahalanobis distance above their share of
//! [`TrackParams::gate_chi2`]): a rejected rotation alone (the planar ambiguity's flipped
//! pose) still lets the position in. Rejected measurements build a candidate track of their
//! own; when [`TrackParams::reacquire_after`] of them in a row agree with one another it
//! replaces the filter (the target really moved), while outliers that scatter never do. The
//! estimate is valid only within [`TrackParams::timeout_s`] of the last accepted measurement,
//! and a prediction needs two accepted measurements (one gives no rate): a stale or blind pose
//! is never reported as valid. A track is *confirmed* ([`TrackEstimate::confirmed`]) once
//! [`TrackParams::confirm_after`] measurements since it started have been accepted, each within
//! the timeout of the one before: a new track, and a track taken up again after a gap longer
//! than the timeout (whose widened gate lets any measurement in), starts unconfirmed, so a lone
//! false positive is never confirmed. What steers a vehicle (`touchdown run`) sends only
//! confirmed tracks.
//!
//! [`landing`] turns the estimate into a landing phase; [`image_plane`] is paper 001's 4-state
//! filter of the marker centre in the image; [`attitude`] brings in the autopilot's attitude
//! (level-frame target, paper 004's yaw correction).

pub mod attitude;
pub mod image_plane;
pub mod landing;

use nalgebra::{Matrix6, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::geometry::{rvec_from_rotation, MarkerToCamera};

/// χ²₃ over χ²₆ at 99.9% (16.27 / 22.46): the share of the 6-dof gate that each of position
/// and rotation, gated apart, gets.
const CHI2_3_OVER_6: f64 = 16.266 / 22.458;

/// Variance of a velocity the filter has not seen yet, (m/s)²: 10 m/s, a fast descent, or a
/// camera turning at 1 rad/s 10 m above the marker.
const START_VELOCITY_VARIANCE: f64 = 100.0;

/// Variance of an angular rate the filter has not seen yet, (rad/s)²: 2 rad/s.
const START_ANGULAR_RATE_VARIANCE: f64 = 4.0;

/// Parameters of [`PoseTracker`] (fields left out of a serialized form take their defaults).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrackParams {
    /// White-noise acceleration of the marker in the camera, m/s² RMS (default 3).
    pub accel_sigma_mps2: f64,
    /// White-noise angular acceleration of an agile camera, rad/s² RMS (default 3): gusts,
    /// attitude corrections, a swaying descent.
    pub angular_accel_sigma_radps2: f64,
    /// The same for a camera flying steadily, rad/s² RMS (default 0.3). The filter runs on it
    /// until a measurement is better explained by the agile value (passes a gate it fails, or
    /// a higher likelihood); it then runs agile until [`TrackParams::agile_hold_s`] have
    /// passed without such a measurement.
    pub calm_angular_accel_sigma_radps2: f64,
    /// How long the filter stays agile after a measurement needed it, seconds (default 2).
    pub agile_hold_s: f64,
    /// Position noise of a measurement without covariance, metres (default 0.02).
    pub position_sigma_m: f64,
    /// Rotation noise of a measurement without covariance, radians (default 0.02).
    pub rotation_sigma_rad: f64,
    /// Floor on a measurement's position noise, metres (default 0.002).
    pub min_position_sigma_m: f64,
    /// Floor on a measurement's rotation noise, radians (default 0.002).
    pub min_rotation_sigma_rad: f64,
    /// Mahalanobis gate on the 6-dof innovation (default 22.46, χ²₆ at 99.9%); position and
    /// rotation are each gated at the matching χ²₃ (16.27 for the default).
    pub gate_chi2: f64,
    /// Restart when this many gated measurements in a row agree with one another (default 3);
    /// a rotation gated out this many times in a row, its position accepted, starts again.
    pub reacquire_after: usize,
    /// Estimate invalid this long after the last accepted measurement, seconds (default 0.5).
    pub timeout_s: f64,
    /// Accepted measurements, each within `timeout_s` of the one before, that confirm a new
    /// or re-acquired track (default 3; 1 confirms every accepted measurement).
    pub confirm_after: usize,
    /// What a frame without an accepted measurement does (default [`MissPolicy::Predict`]).
    pub on_miss: MissPolicy,
}

/// What the filter does on a frame whose marker was missed or whose measurement was gated out.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissPolicy {
    /// Constant-velocity prediction only.
    Predict,
    /// Paper 000's rule: update anyway with the measurement noise multiplied by `k` (100 in the
    /// paper), using the rejected measurement, or the last accepted one when the marker was
    /// missed. The estimate is pulled toward the last seen pose instead of coasting on its
    /// velocity. Neither counts as an accepted measurement for the validity timeout.
    InflateNoise {
        /// Noise multiplier.
        k: f64,
    },
}

impl Default for TrackParams {
    fn default() -> Self {
        Self {
            accel_sigma_mps2: 3.0,
            angular_accel_sigma_radps2: 3.0,
            calm_angular_accel_sigma_radps2: 0.3,
            agile_hold_s: 2.0,
            position_sigma_m: 0.02,
            rotation_sigma_rad: 0.02,
            min_position_sigma_m: 0.002,
            min_rotation_sigma_rad: 0.002,
            gate_chi2: 22.46,
            reacquire_after: 3,
            timeout_s: 0.5,
            confirm_after: 3,
            on_miss: MissPolicy::Predict,
        }
    }
}

/// One value and its rate, with their 2×2 covariance.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Axis {
    x: f64,
    v: f64,
    p: [[f64; 2]; 2],
}

impl Axis {
    fn new(x: f64, var_x: f64, var_v: f64) -> Self {
        Self {
            x,
            v: 0.0,
            p: [[var_x, 0.0], [0.0, var_v]],
        }
    }

    /// Constant-velocity prediction with discrete white-noise acceleration of variance q.
    fn predict(&mut self, dt: f64, q: f64) {
        self.x += self.v * dt;
        let [[p00, p01], [p10, p11]] = self.p;
        let (dt2, dt3, dt4) = (dt * dt, dt * dt * dt, dt * dt * dt * dt);
        self.p = [
            [
                p00 + dt * (p10 + p01) + dt2 * p11 + q * dt4 / 4.0,
                p01 + dt * p11 + q * dt3 / 2.0,
            ],
            [p10 + dt * p11 + q * dt3 / 2.0, p11 + q * dt2],
        ];
    }

    /// Innovation and its variance for a measurement of x with variance r.
    fn innovation(&self, z: f64, r: f64) -> (f64, f64) {
        (z - self.x, self.p[0][0] + r)
    }

    fn update(&mut self, z: f64, r: f64) {
        let (y, s) = self.innovation(z, r);
        let k0 = self.p[0][0] / s;
        let k1 = self.p[1][0] / s;
        self.x += k0 * y;
        self.v += k1 * y;
        let [[p00, p01], [p10, p11]] = self.p;
        self.p = [
            [(1.0 - k0) * p00, (1.0 - k0) * p01],
            [p10 - k1 * p00, p11 - k1 * p01],
        ];
    }
}

#[derive(Clone, Debug, PartialEq)]
struct State {
    /// The last accepted measurement and its variances, for [`MissPolicy::InflateNoise`].
    last: Option<(MarkerToCamera, [f64; 6])>,
    position: [Axis; 3],
    /// θ (always folded to zero between steps) and angular rate, per camera axis.
    attitude: [Axis; 3],
    reference: Rotation3<f64>,
    time_s: f64,
    last_accepted_s: f64,
    /// Measurements accepted since the (re)start: one alone leaves the rates unknown.
    accepted: usize,
    /// Measurements accepted since the track started or was taken up again after a gap longer
    /// than the timeout, each within the timeout of the one before (confirmation).
    in_run: usize,
    /// Rotations gated out in a row while their positions were accepted.
    rotation_rejected_in_row: usize,
    /// The filter runs with the agile angular acceleration until this time.
    agile_until_s: f64,
}

impl State {
    /// A track on one measurement: rates zero, with a large variance. It starts calm: with
    /// its rates unknown, any motion passes the gate until the second measurement.
    fn start(time_s: f64, z: &MarkerToCamera, r: &[f64; 6]) -> Self {
        Self {
            position: std::array::from_fn(|i| {
                Axis::new(z.translation[i], r[i], START_VELOCITY_VARIANCE)
            }),
            attitude: std::array::from_fn(|i| {
                Axis::new(0.0, r[i + 3], START_ANGULAR_RATE_VARIANCE)
            }),
            reference: z.rotation,
            time_s,
            last_accepted_s: time_s,
            accepted: 1,
            in_run: 1,
            rotation_rejected_in_row: 0,
            agile_until_s: f64::NEG_INFINITY,
            last: Some((*z, *r)),
        }
    }

    /// Starts the rotation again on `z` (rate zero, with a large variance), the position kept.
    fn restart_rotation(&mut self, z: &MarkerToCamera, r: &[f64; 6]) {
        self.attitude =
            std::array::from_fn(|i| Axis::new(0.0, r[i + 3], START_ANGULAR_RATE_VARIANCE));
        self.reference = z.rotation;
        self.rotation_rejected_in_row = 0;
    }

    /// Constant-velocity prediction to `time_s`, with the calm or the agile angular
    /// acceleration.
    fn predict_to(&mut self, time_s: f64, params: &TrackParams, agile: bool) {
        let dt = time_s - self.time_s;
        let qw = if agile {
            params.angular_accel_sigma_radps2
        } else {
            params.calm_angular_accel_sigma_radps2
        }
        .powi(2);
        // The marker's position in camera axes also moves when the camera turns: an angular
        // acceleration α swings it across the line of sight by α × t, whose covariance for
        // isotropic α is σ_α²·(|t|²·I − t·tᵀ) — nothing along the ray, so the depth (where
        // a detector's outliers lie) keeps its gate.
        let range_sq: f64 = self.position.iter().map(|a| a.x * a.x).sum();
        let qa = params.accel_sigma_mps2.powi(2);
        for a in &mut self.position {
            a.predict(dt, qa + qw * (range_sq - a.x * a.x));
        }
        for a in &mut self.attitude {
            a.predict(dt, qw);
        }
        self.time_s = time_s;
        fold_attitude(self);
    }

    /// `z` as measured values against this state, whether its position and its rotation each
    /// pass their Mahalanobis gate (`gate_chi2` on the six degrees of freedom, split evenly
    /// between the two), and the log-likelihood of its position (up to a constant).
    fn gate(&self, z: &MarkerToCamera, r: &[f64; 6], gate_chi2: f64) -> Gated {
        let zs = measurement_vector(self, z);
        let (mut d2, mut log_det) = ([0.0; 2], 0.0);
        for k in 0..6 {
            let (y, sv) = axis(self, k).innovation(zs[k], r[k]);
            d2[k / 3] += y * y / sv;
            if k < 3 {
                log_det += sv.ln();
            }
        }
        let gate = gate_chi2 * CHI2_3_OVER_6;
        Gated {
            zs,
            position_ok: d2[0] <= gate,
            rotation_ok: d2[1] <= gate,
            position_log_likelihood: -0.5 * (d2[0] + log_det),
        }
    }

    /// Predicts to `time_s` and folds in `z`, its position and its rotation each if it passes
    /// its gate; whether each did. The prediction is made both calm and agile: when the agile
    /// one lets more of the measurement in, or explains its position better (likelihood), the
    /// filter runs agile for the next `agile_hold_s` (from this frame on). A rotation gated
    /// out alone (a pose flipped by the planar ambiguity, with the position still right)
    /// leaves the rotation to coast on its rate, for at most `reacquire_after − 1` frames:
    /// then the rotation starts again on the measurement.
    fn step_measured(
        &mut self,
        time_s: f64,
        z: &MarkerToCamera,
        r: &[f64; 6],
        params: &TrackParams,
    ) -> (bool, bool) {
        let prior = self.clone();
        self.predict_to(time_s, params, false);
        let calm = self.gate(z, r, params.gate_chi2);
        let mut agile = prior;
        agile.predict_to(time_s, params, true);
        let fast = agile.gate(z, r, params.gate_chi2);
        let count = |g: &Gated| u8::from(g.position_ok) + u8::from(g.rotation_ok);
        if count(&fast) > count(&calm)
            || (count(&fast) == count(&calm)
                && fast.position_log_likelihood > calm.position_log_likelihood)
        {
            self.agile_until_s = time_s + params.agile_hold_s;
        }
        let Gated {
            zs,
            position_ok,
            rotation_ok,
            ..
        } = if time_s < self.agile_until_s {
            agile.agile_until_s = self.agile_until_s;
            *self = agile;
            fast
        } else {
            calm
        };
        update(self, &zs, r, position_ok, rotation_ok);
        if position_ok {
            // After a gap longer than the timeout the gate has widened: the track is taken up
            // again on this measurement, but it must be confirmed anew.
            self.in_run = if self.time_s - self.last_accepted_s <= params.timeout_s {
                self.in_run + 1
            } else {
                1
            };
            self.last_accepted_s = self.time_s;
            self.accepted += 1;
            self.last = Some((*z, *r));
            if rotation_ok {
                self.rotation_rejected_in_row = 0;
            } else {
                self.rotation_rejected_in_row += 1;
                if self.rotation_rejected_in_row >= params.reacquire_after {
                    self.restart_rotation(z, r);
                }
            }
        }
        (position_ok, rotation_ok)
    }
}

/// A measurement against one prediction.
struct Gated {
    /// The measurement as the filter's six values (see [`measurement_vector`]).
    zs: [f64; 6],
    position_ok: bool,
    rotation_ok: bool,
    position_log_likelihood: f64,
}

/// The filtered pose of one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackEstimate {
    /// False when the last accepted measurement is older than the timeout.
    pub valid: bool,
    /// The filtered pose.
    pub marker_to_camera: MarkerToCamera,
    /// Rate of change of the translation (the marker origin in camera axes), m/s.
    pub velocity_mps: Vector3<f64>,
    /// Angular rate (left perturbation, camera axes), rad/s.
    pub angular_velocity_radps: Vector3<f64>,
    /// Whether this frame's measurement was used.
    pub measurement_accepted: bool,
    /// Whether the track has been confirmed ([`TrackParams::confirm_after`] accepted
    /// measurements since it started or was taken up again after a gap).
    pub confirmed: bool,
}

/// The 12-state constant-velocity pose filter.
#[derive(Clone, Debug)]
pub struct PoseTracker {
    params: TrackParams,
    state: Option<State>,
    /// A track of its own on the measurements the gate has been rejecting in a row: when
    /// [`TrackParams::reacquire_after`] of them agree with one another, the target has really
    /// moved and this track replaces the old one; measurements that scatter (a detector's
    /// outliers) never build one.
    candidate: Option<State>,
}

impl PoseTracker {
    /// A tracker with no state yet.
    pub fn new(params: TrackParams) -> Self {
        Self {
            params,
            state: None,
            candidate: None,
        }
    }

    /// The pose extrapolated to `time_s` with the current rates, without changing the state;
    /// `None` before the first measurement or once the estimate is stale. After a single
    /// measurement the rates are zero: the pose seen, a search hint for the detector rather
    /// than an estimate ([`TrackEstimate::valid`] is false there).
    pub fn predict(&self, time_s: f64) -> Option<MarkerToCamera> {
        let s = self.state.as_ref()?;
        let dt = time_s - s.time_s;
        if !(dt >= 0.0) || time_s - s.last_accepted_s > self.params.timeout_s {
            return None;
        }
        let v = Vector3::new(s.position[0].v, s.position[1].v, s.position[2].v);
        let w = Vector3::new(s.attitude[0].v, s.attitude[1].v, s.attitude[2].v);
        Some(MarkerToCamera {
            rotation: Rotation3::from_scaled_axis(w * dt) * s.reference,
            translation: Vector3::new(s.position[0].x, s.position[1].x, s.position[2].x) + v * dt,
        })
    }

    /// Forgets everything.
    pub fn reset(&mut self) {
        self.state = None;
        self.candidate = None;
    }

    fn measurement_variances(&self, covariance: Option<&Matrix6<f64>>) -> [f64; 6] {
        let p = &self.params;
        let mut r = [0.0; 6];
        for (i, ri) in r.iter_mut().enumerate() {
            let (default, floor) = if i < 3 {
                (p.position_sigma_m, p.min_position_sigma_m)
            } else {
                (p.rotation_sigma_rad, p.min_rotation_sigma_rad)
            };
            let var = covariance
                .map(|c| c[(i, i)])
                .filter(|v| v.is_finite() && *v > 0.0)
                .unwrap_or(default * default);
            *ri = var.max(floor * floor);
        }
        r
    }

    /// Advances the filter to `time_s` and folds in this frame's measurement, if any
    /// (`covariance` from [`crate::pose::PoseEstimate`]). Returns `None` before the first
    /// measurement. Timestamps that go backwards restart the filter.
    pub fn step(
        &mut self,
        time_s: f64,
        measurement: Option<(&MarkerToCamera, Option<&Matrix6<f64>>)>,
    ) -> Option<TrackEstimate> {
        let params = self.params;
        if self.state.as_ref().is_some_and(|s| !(time_s >= s.time_s)) {
            self.reset();
        }
        let mut accepted = false;
        let r = measurement.map(|(_, cov)| self.measurement_variances(cov));
        let Some(s) = self.state.as_mut() else {
            let (z, _) = measurement?;
            self.state = Some(State::start(time_s, z, &r.expect("measurement present")));
            return self.estimate(time_s, true);
        };
        let mut inflate_with = s.last;
        if measurement.is_none() {
            let agile = time_s < s.agile_until_s;
            s.predict_to(time_s, &params, agile);
        }
        if let (Some((z, _)), Some(r)) = (measurement, r) {
            let (position_ok, rotation_ok) = s.step_measured(time_s, z, &r, &params);
            accepted = position_ok;
            if position_ok && rotation_ok {
                self.candidate = None;
            } else {
                if !position_ok {
                    inflate_with = Some((*z, r));
                }
                let joined = match self.candidate.as_mut() {
                    Some(c)
                        if time_s >= c.time_s && time_s - c.last_accepted_s <= params.timeout_s =>
                    {
                        c.step_measured(time_s, z, &r, &params) == (true, true)
                    }
                    _ => false,
                };
                if !joined {
                    self.candidate = Some(State::start(time_s, z, &r));
                }
                if self
                    .candidate
                    .as_ref()
                    .is_some_and(|c| c.accepted >= params.reacquire_after)
                {
                    self.state = self.candidate.take();
                    accepted = true;
                }
            }
        }
        if let (MissPolicy::InflateNoise { k }, Some((z, r)), false) =
            (params.on_miss, inflate_with, accepted)
        {
            if let Some(s) = self.state.as_mut() {
                let zs = measurement_vector(s, &z);
                let k = if k.is_finite() && k >= 1.0 { k } else { 1.0 };
                update(s, &zs, &r.map(|v| v * k), true, true);
            }
        }
        self.estimate(time_s, accepted)
    }

    fn estimate(&self, time_s: f64, accepted: bool) -> Option<TrackEstimate> {
        let params = self.params;
        let s = self.state.as_ref()?;
        Some(TrackEstimate {
            // A prediction from a single measurement coasts on rates it has not seen.
            valid: time_s - s.last_accepted_s <= params.timeout_s && (accepted || s.accepted >= 2),
            marker_to_camera: MarkerToCamera {
                rotation: s.reference,
                translation: Vector3::new(s.position[0].x, s.position[1].x, s.position[2].x),
            },
            velocity_mps: Vector3::new(s.position[0].v, s.position[1].v, s.position[2].v),
            angular_velocity_radps: Vector3::new(s.attitude[0].v, s.attitude[1].v, s.attitude[2].v),
            measurement_accepted: accepted,
            confirmed: s.in_run >= params.confirm_after.max(1),
        })
    }
}

/// The measurement as the filter's six measured values: the translation and the small rotation
/// from the current reference.
fn measurement_vector(s: &State, z: &MarkerToCamera) -> [f64; 6] {
    let theta = rvec_from_rotation(&(z.rotation * s.reference.inverse()));
    [
        z.translation.x,
        z.translation.y,
        z.translation.z,
        theta.x,
        theta.y,
        theta.z,
    ]
}

/// Axis k of the state: 0–2 position, 3–5 attitude.
fn axis(s: &State, k: usize) -> Axis {
    if k < 3 {
        s.position[k]
    } else {
        s.attitude[k - 3]
    }
}

/// Folds the measured values `zs` (variances `r`) into the position and the rotation, each
/// where asked.
fn update(s: &mut State, zs: &[f64; 6], r: &[f64; 6], position: bool, rotation: bool) {
    for k in 0..3 {
        if position {
            s.position[k].update(zs[k], r[k]);
        }
        if rotation {
            s.attitude[k].update(zs[k + 3], r[k + 3]);
        }
    }
    fold_attitude(s);
}

/// Moves the estimated small rotation θ into the reference rotation.
fn fold_attitude(s: &mut State) {
    let theta = Vector3::new(s.attitude[0].x, s.attitude[1].x, s.attitude[2].x);
    s.reference = Rotation3::from_scaled_axis(theta) * s.reference;
    for a in &mut s.attitude {
        a.x = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::SplitMix64;

    fn pose_at(t: f64) -> MarkerToCamera {
        MarkerToCamera {
            rotation: Rotation3::from_scaled_axis(Vector3::new(0.1, -0.05, 0.3 + 0.2 * t)),
            translation: Vector3::new(0.2 + 0.5 * t, -0.1, 5.0 - 1.0 * t),
        }
    }

    #[test]
    fn smooths_noise_and_estimates_velocity() {
        // A steady turn (no angular acceleration): the default 3 rad/s² would also let the
        // marker swing sideways by 3 rad/s² × 5 m, which this motion never does.
        let mut tracker = PoseTracker::new(TrackParams {
            angular_accel_sigma_radps2: 0.5,
            ..TrackParams::default()
        });
        let mut rng = SplitMix64::new(1);
        let (mut raw_err, mut filt_err) = (0.0, 0.0);
        let mut last = None;
        for i in 0..120 {
            let t = i as f64 / 30.0;
            let truth = pose_at(t);
            let mut z = truth;
            z.translation += Vector3::new(rng.gaussian(), rng.gaussian(), rng.gaussian()) * 0.02;
            let est = tracker.step(t, Some((&z, None))).unwrap();
            if i >= 30 {
                raw_err += (z.translation - truth.translation).norm_squared();
                filt_err += (est.marker_to_camera.translation - truth.translation).norm_squared();
            }
            last = Some(est);
        }
        assert!(
            filt_err < 0.5 * raw_err,
            "filtered {filt_err} vs raw {raw_err}"
        );
        let last = last.unwrap();
        assert!(
            (last.velocity_mps - Vector3::new(0.5, 0.0, -1.0)).norm() < 0.15,
            "{}",
            last.velocity_mps
        );
        assert!((last.angular_velocity_radps.z - 0.2).abs() < 0.05);
        assert!(last.valid);
    }

    #[test]
    fn goes_invalid_after_the_timeout_and_rejects_outliers() {
        let p = TrackParams::default();
        let mut tracker = PoseTracker::new(p);
        assert!(tracker.step(0.0, None).is_none());
        for i in 0..10 {
            let t = i as f64 * 0.1;
            tracker.step(t, Some((&pose_at(t), None)));
        }
        // Predictions without measurements stay valid up to the timeout, then not.
        assert!(tracker.step(1.0 + p.timeout_s * 0.5, None).unwrap().valid);
        let stale = tracker.step(1.0 + p.timeout_s * 1.5, None).unwrap();
        assert!(!stale.valid);
        // A wild measurement is gated out...
        let mut tracker = PoseTracker::new(p);
        for i in 0..10 {
            let t = i as f64 * 0.1;
            tracker.step(t, Some((&pose_at(t), None)));
        }
        let mut wild = pose_at(1.0);
        wild.translation.x += 3.0;
        let e = tracker.step(1.0, Some((&wild, None))).unwrap();
        assert!(!e.measurement_accepted);
        assert!((e.marker_to_camera.translation - pose_at(1.0).translation).norm() < 0.1);
        // ...but a target that really moved is re-acquired (the wild one above was the first).
        for k in 1..p.reacquire_after {
            let t = 1.0 + k as f64 * 0.1;
            let mut moved = pose_at(t);
            moved.translation.x += 3.0;
            let e = tracker.step(t, Some((&moved, None))).unwrap();
            if k + 1 == p.reacquire_after {
                assert!(e.measurement_accepted);
                assert!((e.marker_to_camera.translation - moved.translation).norm() < 0.01);
            } else {
                assert!(!e.measurement_accepted);
            }
        }
    }

    #[test]
    fn outliers_that_scatter_never_take_over() {
        let p = TrackParams::default();
        let mut tracker = PoseTracker::new(p);
        let mut rng = SplitMix64::new(7);
        let fps = 15.0;
        for i in 0..15 {
            let t = i as f64 / fps;
            tracker.step(t, Some((&pose_at(t), None)));
        }
        // Four wild measurements in a row, each 3–5 m off in its own direction (a detector
        // locking on look-alikes around the pad): more than `reacquire_after`, but no two agree.
        for i in 15..19 {
            let t = i as f64 / fps;
            let mut wild = pose_at(t);
            let dir = Vector3::new(rng.gaussian(), rng.gaussian(), 0.0).normalize();
            wild.translation += dir * rng.range(3.0, 5.0);
            let e = tracker.step(t, Some((&wild, None))).unwrap();
            assert!(!e.measurement_accepted, "frame {i}");
            assert!(
                (e.marker_to_camera.translation - pose_at(t).translation).norm() < 0.05,
                "frame {i}: {}",
                e.marker_to_camera.translation
            );
        }
        // The true pose is taken again at once.
        let t = 19.0 / fps;
        let e = tracker.step(t, Some((&pose_at(t), None))).unwrap();
        assert!(e.measurement_accepted && e.valid);
    }

    #[test]
    fn a_flipped_rotation_keeps_the_position() {
        let p = TrackParams::default();
        let mut tracker = PoseTracker::new(p);
        for i in 0..10 {
            let t = i as f64 * 0.1;
            tracker.step(t, Some((&pose_at(t), None)));
        }
        // The planar ambiguity's other pose: right position, rotation 40° off.
        let mut flipped = pose_at(1.0);
        flipped.rotation =
            Rotation3::from_scaled_axis(Vector3::new(0.7, 0.0, 0.0)) * flipped.rotation;
        let e = tracker.step(1.0, Some((&flipped, None))).unwrap();
        assert!(e.measurement_accepted, "the position is used");
        let rot_err = (e.marker_to_camera.rotation * pose_at(1.0).rotation.inverse()).angle();
        assert!(rot_err < 0.01, "rotation {rot_err} rad off");
        // A rotation that stays different is believed after `reacquire_after` frames.
        let mut last = e;
        for k in 1..p.reacquire_after {
            let t = 1.0 + k as f64 * 0.1;
            let mut z = pose_at(t);
            z.rotation = Rotation3::from_scaled_axis(Vector3::new(0.7, 0.0, 0.0)) * z.rotation;
            last = tracker.step(t, Some((&z, None))).unwrap();
        }
        let t = 1.0 + (p.reacquire_after - 1) as f64 * 0.1;
        let mut z = pose_at(t);
        z.rotation = Rotation3::from_scaled_axis(Vector3::new(0.7, 0.0, 0.0)) * z.rotation;
        assert!((last.marker_to_camera.rotation * z.rotation.inverse()).angle() < 0.01);
    }

    #[test]
    fn follows_the_sideways_swing_of_a_rolling_camera_far_away() {
        // The camera 8 m up rolls ±0.08 rad at 5 rad/s (2 rad/s² of angular acceleration):
        // the marker swings sideways in camera axes at up to 16 m/s², far beyond the 3 m/s²
        // of linear acceleration. Every measurement is exact and must be followed: the calm
        // filter lags until the first swing fails its gate (within 5 cm), then runs agile.
        let mut tracker = PoseTracker::new(TrackParams::default());
        let fps = 15.0;
        let (mut first_second, mut worst): (f64, f64) = (0.0, 0.0);
        for i in 0..60 {
            let t = i as f64 / fps;
            let roll = 0.08 * (5.0 * t).sin();
            let turn = Rotation3::from_scaled_axis(Vector3::new(0.0, roll, 0.0));
            let z = MarkerToCamera {
                rotation: turn,
                translation: turn * Vector3::new(0.0, 0.0, 8.0),
            };
            let e = tracker.step(t, Some((&z, None))).unwrap();
            assert!(e.measurement_accepted, "frame {i}");
            let err = (e.marker_to_camera.translation - z.translation).norm();
            if i < 15 {
                first_second = first_second.max(err);
            } else {
                worst = worst.max(err);
            }
        }
        assert!(
            first_second < 0.05,
            "{first_second} m behind in the first second"
        );
        assert!(worst < 0.01, "{worst} m behind after it");
    }

    #[test]
    fn a_prediction_from_one_measurement_is_not_valid() {
        let mut tracker = PoseTracker::new(TrackParams::default());
        let first = tracker.step(0.0, Some((&pose_at(0.0), None))).unwrap();
        assert!(first.valid, "the measurement itself");
        // Still a search hint for the detector: the pose seen, with no motion.
        let hint = tracker.predict(0.05).expect("hint");
        assert!((hint.translation - pose_at(0.0).translation).norm() < 1e-12);
        let coasting = tracker.step(0.1, None).unwrap();
        assert!(!coasting.valid, "no rate seen yet");
        tracker.step(0.2, Some((&pose_at(0.2), None)));
        assert!(tracker.step(0.3, None).unwrap().valid);
    }

    #[test]
    fn a_new_track_is_confirmed_after_consistent_measurements_only() {
        let p = TrackParams::default();
        let mut tracker = PoseTracker::new(p);
        for i in 0..p.confirm_after {
            let t = i as f64 * 0.1;
            let e = tracker.step(t, Some((&pose_at(t), None))).unwrap();
            assert!(e.measurement_accepted && e.valid, "frame {i}");
            assert_eq!(e.confirmed, i + 1 >= p.confirm_after, "frame {i}");
        }
        // A miss within the timeout keeps the confirmation; the next measurement extends it.
        let t = p.confirm_after as f64 * 0.1;
        assert!(tracker.step(t, None).unwrap().confirmed);
    }

    #[test]
    fn a_lone_false_positive_after_a_loss_is_not_confirmed() {
        // Tracked for a second, lost for longer than the timeout, then one false detection 2 m
        // away (clutter): the widened gate takes it, but it is a new run, unconfirmed.
        let p = TrackParams::default();
        let mut tracker = PoseTracker::new(p);
        for i in 0..10 {
            let t = i as f64 * 0.1;
            tracker.step(t, Some((&pose_at(t), None)));
        }
        assert!(tracker.step(0.95, None).unwrap().confirmed);
        let t = 0.9 + 1.5 * p.timeout_s;
        assert!(!tracker.step(t - 0.05, None).unwrap().valid);
        let mut wrong = pose_at(t);
        wrong.translation.x += 2.0;
        let e = tracker.step(t, Some((&wrong, None))).unwrap();
        assert!(!e.confirmed, "a single measurement after the loss: {e:?}");
        // The marker itself seen again, frame after frame: confirmed again after the rule's
        // number of frames (its candidate track takes over from the false one).
        let mut confirmed_at = None;
        for k in 1..=6 {
            let tk = t + k as f64 * 0.1;
            let e = tracker.step(tk, Some((&pose_at(tk), None))).unwrap();
            if e.confirmed && confirmed_at.is_none() {
                confirmed_at = Some(k);
                assert!((e.marker_to_camera.translation - pose_at(tk).translation).norm() < 0.05);
            }
        }
        assert_eq!(
            confirmed_at,
            Some(p.confirm_after),
            "frames to confirm again"
        );
    }

    #[test]
    fn prediction_extrapolates_and_expires() {
        let p = TrackParams::default();
        let mut tracker = PoseTracker::new(p);
        assert!(tracker.predict(0.0).is_none());
        for i in 0..60 {
            let t = i as f64 / 30.0;
            tracker.step(t, Some((&pose_at(t), None)));
        }
        let t = 59.0 / 30.0 + 0.1;
        let predicted = tracker.predict(t).unwrap();
        assert!(
            (predicted.translation - pose_at(t).translation).norm() < 0.02,
            "{}",
            predicted.translation
        );
        assert!(tracker.predict(59.0 / 30.0 + 2.0 * p.timeout_s).is_none());
    }

    #[test]
    fn time_going_backwards_restarts() {
        let mut tracker = PoseTracker::new(TrackParams::default());
        tracker.step(5.0, Some((&pose_at(0.0), None)));
        assert!(tracker.step(1.0, None).is_none());
    }

    #[test]
    fn paper000_noise_inflation_holds_the_last_pose_where_prediction_coasts() {
        let run = |on_miss: MissPolicy| {
            let mut tracker = PoseTracker::new(TrackParams {
                on_miss,
                ..TrackParams::default()
            });
            let mut last = None;
            for i in 0..60 {
                let t = i as f64 / 30.0;
                // Detections up to 1 s, then a 0.4 s dropout.
                let z = (i < 30).then(|| pose_at(t));
                last = tracker.step(t, z.as_ref().map(|p| (p, None)));
                if i == 41 {
                    break;
                }
            }
            last.expect("estimate")
        };
        let predicted = run(MissPolicy::Predict);
        let inflated = run(MissPolicy::InflateNoise { k: 100.0 });
        let truth_now = pose_at(41.0 / 30.0).translation;
        let last_seen = pose_at(29.0 / 30.0).translation;
        // Prediction follows the motion on; inflation stays near the last pose seen.
        assert!((predicted.marker_to_camera.translation - truth_now).norm() < 0.05);
        let to_last = (inflated.marker_to_camera.translation - last_seen).norm();
        assert!(to_last < (predicted.marker_to_camera.translation - last_seen).norm() / 2.0);
        // Both still valid 0.4 s after the last measurement (timeout 0.5 s), and neither
        // counts the inflated updates as accepted measurements.
        assert!(predicted.valid && inflated.valid);
        assert!(!predicted.measurement_accepted && !inflated.measurement_accepted);
    }
}
