//! The landing state machine: search, approach, hover, descend, touchdown, lost — the phase is
//! written with every `touchdown run` line. Two policies:
//!
//! - [`LandingPolicy::HoverThenDescend`] (paper 000, section 4.4): approach until over the marker
//!   at the hover altitude (1.5 m), hover there, descend once the horizontal error has stayed
//!   below 15 cm for 10 s, touchdown below 0.3 m;
//! - [`LandingPolicy::AltitudePhases`] (paper 003, section 5.2.1): approaching above 8Δ,
//!   hovering from 3Δ to 8Δ, descending from 1Δ to 3Δ, touchdown below 1Δ (Δ = 1 m by default).
//!
//! Both report `search` before the first valid estimate and `lost` when the estimate has gone
//! invalid (the tracker's timeout); a marker that comes back resumes at the phase its altitude
//! gives, except that paper 000's policy stays committed to a descent it has started.

use crate::geometry::AltitudePhase;
use serde::Serialize;

/// A landing phase.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// No estimate yet.
    Search,
    /// Flying toward the marker / down to the hover altitude.
    Approach,
    /// Holding over the marker.
    Hover,
    /// Descending onto it.
    Descend,
    /// On it, or low enough to cut the motors.
    Touchdown,
    /// The estimate went invalid.
    Lost,
}

/// How phases follow from the estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LandingPolicy {
    /// Paper 000: hover at `hover_altitude_m`, descend after `hold_s` with the horizontal error
    /// below `max_error_m`, touchdown below `touchdown_altitude_m`.
    HoverThenDescend {
        /// Hover altitude (1.5 m in the paper).
        hover_altitude_m: f64,
        /// Time the error must stay small before descending (10 s).
        hold_s: f64,
        /// Horizontal error allowed while holding (0.15 m).
        max_error_m: f64,
        /// Touchdown below this altitude.
        touchdown_altitude_m: f64,
    },
    /// Paper 003: phases by altitude in units of `delta_m`.
    AltitudePhases {
        /// Δ (1 m in the paper).
        delta_m: f64,
    },
}

impl LandingPolicy {
    /// Paper 000's numbers.
    pub fn paper000() -> Self {
        LandingPolicy::HoverThenDescend {
            hover_altitude_m: 1.5,
            hold_s: 10.0,
            max_error_m: 0.15,
            touchdown_altitude_m: 0.3,
        }
    }

    /// Paper 003's phases with Δ = `delta_m`.
    pub fn paper003(delta_m: f64) -> Self {
        LandingPolicy::AltitudePhases { delta_m }
    }
}

/// The state machine.
#[derive(Clone, Debug)]
pub struct LandingLogic {
    policy: LandingPolicy,
    phase: Phase,
    /// Furthest phase reached (paper 000's policy stays committed to a started descent).
    furthest: Phase,
    /// Since when the horizontal error has been small at the hover altitude.
    holding_since_s: Option<f64>,
}

/// What the state machine needs from one frame's estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LandingInput {
    /// Camera height above the marker plane, metres.
    pub altitude_m: f64,
    /// Horizontal distance of the camera from the marker centre, metres.
    pub horizontal_error_m: f64,
}

impl LandingLogic {
    /// Starts in [`Phase::Search`].
    pub fn new(policy: LandingPolicy) -> Self {
        Self {
            policy,
            phase: Phase::Search,
            furthest: Phase::Search,
            holding_since_s: None,
        }
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Advances to `time_s` with this frame's valid estimate, or `None` when there is none.
    pub fn step(&mut self, time_s: f64, input: Option<LandingInput>) -> Phase {
        let Some(input) =
            input.filter(|i| i.altitude_m.is_finite() && i.horizontal_error_m.is_finite())
        else {
            self.holding_since_s = None;
            if self.phase != Phase::Search {
                self.phase = Phase::Lost;
            }
            return self.phase;
        };
        let phase = match self.policy {
            LandingPolicy::AltitudePhases { delta_m } => {
                match AltitudePhase::of(input.altitude_m, delta_m) {
                    AltitudePhase::Approaching => Phase::Approach,
                    AltitudePhase::Hovering => Phase::Hover,
                    AltitudePhase::Descending => Phase::Descend,
                    AltitudePhase::TouchDown => Phase::Touchdown,
                }
            }
            LandingPolicy::HoverThenDescend {
                hover_altitude_m,
                hold_s,
                max_error_m,
                touchdown_altitude_m,
            } => {
                if input.altitude_m < touchdown_altitude_m {
                    Phase::Touchdown
                } else if self.furthest >= Phase::Descend {
                    // Committed to the descent.
                    Phase::Descend
                } else if input.altitude_m > hover_altitude_m * 1.2 {
                    self.holding_since_s = None;
                    Phase::Approach
                } else {
                    if input.horizontal_error_m <= max_error_m {
                        let since = *self.holding_since_s.get_or_insert(time_s);
                        if time_s - since >= hold_s {
                            Phase::Descend
                        } else {
                            Phase::Hover
                        }
                    } else {
                        self.holding_since_s = None;
                        Phase::Hover
                    }
                }
            }
        };
        self.phase = phase;
        if phase > self.furthest && phase != Phase::Lost {
            self.furthest = phase;
        }
        phase
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(alt: f64, err: f64) -> Option<LandingInput> {
        Some(LandingInput {
            altitude_m: alt,
            horizontal_error_m: err,
        })
    }

    #[test]
    fn paper000_hovers_ten_seconds_on_target_before_descending() {
        let mut l = LandingLogic::new(LandingPolicy::paper000());
        assert_eq!(l.step(0.0, None), Phase::Search);
        assert_eq!(l.step(0.1, at(6.0, 1.0)), Phase::Approach);
        assert_eq!(l.step(1.0, at(1.5, 0.4)), Phase::Hover);
        // On target from t = 2 s; a wobble at t = 5 s restarts the clock.
        assert_eq!(l.step(2.0, at(1.5, 0.1)), Phase::Hover);
        assert_eq!(l.step(5.0, at(1.5, 0.2)), Phase::Hover);
        assert_eq!(l.step(6.0, at(1.5, 0.1)), Phase::Hover);
        assert_eq!(l.step(15.9, at(1.5, 0.1)), Phase::Hover);
        assert_eq!(l.step(16.0, at(1.5, 0.1)), Phase::Descend);
        assert_eq!(l.step(17.0, at(0.8, 0.3)), Phase::Descend);
        assert_eq!(l.step(17.5, None), Phase::Lost);
        assert_eq!(l.step(17.6, at(0.7, 0.2)), Phase::Descend);
        assert_eq!(l.step(18.0, at(0.2, 0.05)), Phase::Touchdown);
    }

    #[test]
    fn paper003_phases_follow_the_altitude() {
        let mut l = LandingLogic::new(LandingPolicy::paper003(1.0));
        let phases: Vec<Phase> = [12.0, 8.5, 7.0, 3.5, 2.0, 1.2, 0.6]
            .iter()
            .enumerate()
            .map(|(i, &a)| l.step(i as f64, at(a, 0.0)))
            .collect();
        assert_eq!(
            phases,
            [
                Phase::Approach,
                Phase::Approach,
                Phase::Hover,
                Phase::Hover,
                Phase::Descend,
                Phase::Descend,
                Phase::Touchdown
            ]
        );
        assert_eq!(l.step(10.0, None), Phase::Lost);
        // A NaN altitude is no estimate.
        assert_eq!(l.step(11.0, at(f64::NAN, 0.0)), Phase::Lost);
    }
}
