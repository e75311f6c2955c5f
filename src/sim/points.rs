//! Point patterns for the point families: self-luminous LEDs with bloom (paper 002 §4.1's
//! infrared LEDs), balls lying on the ground (its orange table-tennis balls, §4.2) and coloured
//! dots printed on paper (paper 004's red, green, blue and yellow circles).
//!
//! Everything is in the marker frame (x right and y up on the print, z up from the ground), so
//! a pattern moves with the marker in the scenarios that slide or spin it. The renderer draws
//! the pattern's board as the scene's print and the objects on and above it:
//! - an LED is a disc facing up that emits light of its own, independent of the scene's
//!   illumination (it is as bright at night as by day), and a share of its light blooms into
//!   a Gaussian halo around it (lens flare, the sensor's charge spill);
//! - a ball is a Lambertian sphere resting on the ground, lit from the sun when the frame has
//!   one (then it casts a shadow) and from the sky above otherwise;
//! - a dot is a coloured disc printed flat on the ground.
//!
//! Colours are linear RGB reflectances; a gray sensor sees their BT.601 luminance.

use serde::{Deserialize, Serialize};

/// An LED: a small disc facing up that emits light.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Led {
    /// Centre, marker frame, metres (z above the ground).
    pub position_m: [f64; 3],
    /// Radius of the emitting disc, metres.
    pub radius_m: f64,
    /// Radiance relative to white paper in daylight (1: as bright as sunlit paper, which
    /// fills the sensor's full well at exposure 1; a high-power LED is hundreds).
    pub radiance: f64,
    /// Colour of the light, linear RGB factors on the gray radiance (an infrared LED seen
    /// by a gray camera: [1, 1, 1]); normalised to luminance 1 by the renderer.
    pub colour: [f64; 3],
}

/// The share of an LED's light spread around it, as a Gaussian of `sigma_px` pixels.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bloom {
    /// Share of the light in the halo, in [0, 1].
    pub fraction: f64,
    /// Spread of the halo, pixels (a property of the lens and sensor, not of the distance).
    pub sigma_px: f64,
}

impl Default for Bloom {
    fn default() -> Self {
        Self {
            fraction: 0.1,
            sigma_px: 2.5,
        }
    }
}

/// A ball resting on the ground (it touches the plane below its centre).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ball {
    /// Where it touches the ground, marker frame, metres.
    pub center_m: (f64, f64),
    /// Radius, metres.
    pub radius_m: f64,
    /// Linear RGB reflectance.
    pub albedo: [f64; 3],
}

/// A disc printed flat on the ground.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dot {
    /// Centre, marker frame, metres.
    pub center_m: (f64, f64),
    /// Radius, metres.
    pub radius_m: f64,
    /// Linear RGB reflectance.
    pub albedo: [f64; 3],
}

/// What a scene holds besides its print: LEDs, balls and dots.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointObjects {
    /// Self-luminous LEDs.
    pub leds: Vec<Led>,
    /// How the LEDs' light blooms.
    pub bloom: Bloom,
    /// Balls on the ground.
    pub balls: Vec<Ball>,
    /// Coloured discs on the ground.
    pub dots: Vec<Dot>,
}

impl PointObjects {
    /// Whether there is nothing.
    pub fn is_empty(&self) -> bool {
        self.leds.is_empty() && self.balls.is_empty() && self.dots.is_empty()
    }
}

/// BT.601 luminance of a linear RGB value.
pub fn luminance(rgb: [f64; 3]) -> f64 {
    0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2]
}

/// The papers' point patterns, with the layouts touchdown uses (the papers give the sizes,
/// not every position; ours are asymmetric so that the yaw is unambiguous).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum PointPattern {
    /// Paper 002 §4.1: four high-power infrared LEDs spanning 38 cm on a black board, three in
    /// an isosceles triangle (L, M, R) and a fourth (V) for the confidence check.
    IrLeds,
    /// Paper 002 §4.2: four orange table-tennis balls (40 mm) on black cardboard, spanning
    /// 40 cm, in the `leds` layout (the `balls` family's own, [`crate::markers::balls::BallLayout`]).
    Balls,
    /// Paper 004: red, green, blue and yellow circles on white paper.
    Dots,
}

/// Orange of a table-tennis ball, linear RGB.
const ORANGE: [f64; 3] = crate::markers::balls::BALL_ALBEDO;

impl PointPattern {
    /// The pattern a point family is (rendered as its own objects, not a printed marker),
    /// `None` for the printed families.
    pub fn of_family(family: crate::markers::Family) -> Option<Self> {
        use crate::markers::Family;
        match family {
            Family::Leds => Some(Self::IrLeds),
            Family::Balls => Some(Self::Balls),
            Family::Dots => Some(Self::Dots),
            _ => None,
        }
    }

    /// Side of the square board under the points at the papers' sizes, metres: the scene's
    /// print.
    pub fn board_side_m(self) -> f64 {
        match self {
            PointPattern::IrLeds => crate::markers::leds::DEFAULT_SIDE_M,
            PointPattern::Balls => crate::markers::balls::DEFAULT_SIDE_M,
            PointPattern::Dots => crate::markers::dots::DEFAULT_SIDE_M,
        }
    }

    /// The board's print level (0 black ink, 255 white paper).
    pub fn board_level(self) -> u8 {
        match self {
            PointPattern::IrLeds | PointPattern::Balls => 0,
            PointPattern::Dots => 255,
        }
    }

    /// The points' centres, marker frame, metres: what a point detector locates (for a ball
    /// its centre, above the ground by its radius).
    pub fn keypoints_m(self) -> Vec<[f64; 3]> {
        let o = self.objects();
        o.leds
            .iter()
            .map(|l| l.position_m)
            .chain(
                o.balls
                    .iter()
                    .map(|b| [b.center_m.0, b.center_m.1, b.radius_m]),
            )
            .chain(o.dots.iter().map(|d| [d.center_m.0, d.center_m.1, 0.0]))
            .collect()
    }

    /// The pattern's objects on its own board ([`Self::board_side_m`]).
    pub fn objects(self) -> PointObjects {
        self.objects_sized(self.board_side_m())
    }

    /// The pattern's objects on a board of side `side_m`: the layout scales with the board.
    /// The LEDs' layout is the `leds` family's own ([`crate::markers::leds::LedLayout`]).
    pub fn objects_sized(self, side_m: f64) -> PointObjects {
        let mut o = self.objects_at_paper_size();
        if let PointPattern::IrLeds = self {
            let layout = crate::markers::leds::LedLayout { side_m };
            for (led, c) in o.leds.iter_mut().zip(layout.centers_m()) {
                led.position_m = [c.x, c.y, c.z];
                led.radius_m = layout.led_radius_m();
            }
            return o;
        }
        if let PointPattern::Balls = self {
            let layout = crate::markers::balls::BallLayout { side_m };
            for (ball, c) in o.balls.iter_mut().zip(layout.centers_m()) {
                ball.center_m = (c.x, c.y);
                ball.radius_m = layout.ball_radius_m();
            }
            return o;
        }
        let layout = crate::markers::dots::DotLayout { side_m };
        for (dot, c) in o.dots.iter_mut().zip(layout.centers_m()) {
            dot.center_m = (c.x, c.y);
            dot.radius_m = layout.dot_radius_m();
        }
        o
    }

    fn objects_at_paper_size(self) -> PointObjects {
        match self {
            PointPattern::IrLeds => {
                // Placed by `objects_sized` from the family's layout.
                let led = Led {
                    position_m: [0.0; 3],
                    radius_m: 0.0,
                    radiance: 300.0,
                    colour: [1.0; 3],
                };
                PointObjects {
                    leds: vec![led; 4],
                    ..Default::default()
                }
            }
            PointPattern::Balls => {
                // Placed by `objects_sized` from the family's layout.
                let ball = Ball {
                    center_m: (0.0, 0.0),
                    radius_m: 0.0,
                    albedo: ORANGE,
                };
                PointObjects {
                    balls: vec![ball; 4],
                    ..Default::default()
                }
            }
            PointPattern::Dots => {
                // Placed by `objects_sized` from the family's layout.
                let dots = crate::markers::dots::ALBEDO
                    .iter()
                    .map(|&albedo| Dot {
                        center_m: (0.0, 0.0),
                        radius_m: 0.0,
                        albedo,
                    })
                    .collect();
                PointObjects {
                    dots,
                    ..Default::default()
                }
            }
        }
    }
}
