//! The balls' colour: a binary look-up table of candidate ball colours (paper 002 §4.2), 32
//! levels a channel (32³ bits, 4 KiB), built from a range of hue, saturation and value.
//!
//! A colour (R, G, B), 8-bit as the camera encodes it, is a ball's when its hue lies in
//! [`HsvRange::hue_deg`] (degrees, 0 red, 60 yellow), its saturation (max − min)/max is at
//! least [`HsvRange::min_saturation`] and its value max/255 at least [`HsvRange::min_value`].
//! The table answers for the centre of each 8×8×8 cell of the RGB cube (the levels 4, 12, …,
//! 252), so a colour within 4 levels of the range's border may fall either way. The default
//! is an orange table-tennis ball in daylight and shade: hue 8°–45° (the ball in sunlight sits
//! near 30°; its shaded side and a warm dusk move it toward red), saturation from 0.45 (the
//! highlight desaturates it), value from 0.12 (shade and dusk).

use serde::{Deserialize, Serialize};

use crate::markers::MarkerError;

/// Levels a channel in the table.
pub const LEVELS: usize = 32;

/// A range of colours in HSV.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HsvRange {
    /// Hue from, to, degrees (the range may wrap through 0: (340, 20) is red).
    pub hue_deg: (f64, f64),
    /// Least saturation, in [0, 1].
    pub min_saturation: f64,
    /// Least value (the brightest channel over 255), in [0, 1].
    pub min_value: f64,
}

impl Default for HsvRange {
    fn default() -> Self {
        Self {
            hue_deg: (8.0, 45.0),
            min_saturation: 0.45,
            min_value: 0.12,
        }
    }
}

impl HsvRange {
    /// Parses `H0,H1,S,V` (degrees, degrees, share, share), the `--ball-hsv` option.
    pub fn parse(text: &str) -> Option<Self> {
        let v: Vec<f64> = text
            .split(',')
            .map(|s| s.trim().parse::<f64>().ok())
            .collect::<Option<_>>()?;
        let [h0, h1, s, val] = v[..] else {
            return None;
        };
        let r = Self {
            hue_deg: (h0, h1),
            min_saturation: s,
            min_value: val,
        };
        r.check().ok().map(|_| r)
    }

    /// Whether the range is usable: hues in [0, 360], shares in [0, 1].
    pub fn check(&self) -> Result<(), MarkerError> {
        let hue = |name, v: f64| {
            if (0.0..=360.0).contains(&v) {
                Ok(())
            } else {
                Err(MarkerError::Invalid {
                    name,
                    value: v,
                    must: "a hue in [0, 360] degrees",
                })
            }
        };
        let share = |name, v: f64| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(MarkerError::Invalid {
                    name,
                    value: v,
                    must: "in [0, 1]",
                })
            }
        };
        hue("ball_hsv.hue_from", self.hue_deg.0)?;
        hue("ball_hsv.hue_to", self.hue_deg.1)?;
        share("ball_hsv.min_saturation", self.min_saturation)?;
        share("ball_hsv.min_value", self.min_value)
    }

    /// Whether the colour (R, G, B) lies in the range (exactly, not through the table).
    pub fn contains(&self, rgb: [u8; 3]) -> bool {
        let [r, g, b] = rgb.map(f64::from);
        Hsv::of(r, g, b).is_some_and(|hsv| self.holds(&hsv))
    }

    /// Whether a colour of hue, saturation and value `hsv` lies in the range.
    #[inline]
    fn holds(&self, hsv: &Hsv) -> bool {
        let (h0, h1) = self.hue_deg;
        let hue = if h0 <= h1 {
            (h0..=h1).contains(&hsv.hue_deg)
        } else {
            hsv.hue_deg >= h0 || hsv.hue_deg <= h1
        };
        hsv.value >= self.min_value && hsv.saturation >= self.min_saturation && hue
    }
}

/// A colour's hue, saturation and value, as [`HsvRange`] tests them.
struct Hsv {
    /// Degrees in [0, 360).
    hue_deg: f64,
    /// (max − min) / max.
    saturation: f64,
    /// max / 255.
    value: f64,
}

impl Hsv {
    /// Of the 8-bit levels (R, G, B) given as `f64`; `None` for a gray (black included),
    /// which has no hue and is in no range.
    #[inline]
    fn of(r: f64, g: f64, b: f64) -> Option<Self> {
        let max = r.max(g).max(b);
        let min = r.min(g).min(b);
        if max <= 0.0 || max == min {
            return None;
        }
        let d = max - min;
        // Only red's sector reaches below 0 (to −60°); adding 360 there is what
        // `rem_euclid(360.0)` does, without its software `fmod`.
        let hue_deg = if max == r {
            let h = 60.0 * ((g - b) / d);
            if h < 0.0 {
                h + 360.0
            } else {
                h
            }
        } else if max == g {
            60.0 * ((b - r) / d + 2.0)
        } else {
            60.0 * ((r - g) / d + 4.0)
        };
        Some(Self {
            hue_deg,
            saturation: d / max,
            value: max / 255.0,
        })
    }
}

/// The binary table: bit (r >> 3, g >> 3, b >> 3) says whether that cell is a ball's colour.
#[derive(Clone, Debug, PartialEq)]
pub struct ColourTable {
    bits: Vec<u64>,
}

/// A white balance: gains on R, G and B in linear light (sRGB decoded), applied to a colour
/// before it is tested. [`WhiteBalance::NEUTRAL`] changes nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WhiteBalance(pub [f64; 3]);

impl WhiteBalance {
    /// No correction.
    pub const NEUTRAL: Self = Self([1.0; 3]);

    /// The balance that makes `white` (a white surface's colour as the camera gave it, 8-bit
    /// sRGB) neutral gray of the same mean linear level; `None` for a white too dark or with a
    /// black channel to tell.
    pub fn from_white(white: [f64; 3]) -> Option<Self> {
        let lin = white.map(|v| srgb_to_linear(v / 255.0));
        let mean = lin.iter().sum::<f64>() / 3.0;
        if lin.iter().any(|&c| c < 0.02) {
            return None;
        }
        Some(Self(lin.map(|c| mean / c)))
    }

    /// `rgb` corrected: each channel's linear level times its gain, clipped, as 8-bit sRGB.
    pub fn apply(&self, rgb: [u8; 3]) -> [u8; 3] {
        [0, 1, 2].map(|c| self.channel(c, rgb[c]))
    }

    /// The correction tabulated for every 8-bit level: [`BalanceLut::apply`] gives what
    /// [`Self::apply`] does without its six powers a colour (a frame tests a few hundred).
    pub fn lut(&self) -> BalanceLut {
        BalanceLut(std::array::from_fn(|c| {
            std::array::from_fn(|v| self.channel(c, v as u8))
        }))
    }

    /// Channel `c`'s 8-bit value `v` corrected.
    fn channel(&self, c: usize, v: u8) -> u8 {
        if self.0[c] == 1.0 {
            return v;
        }
        let lin = srgb_to_linear(f64::from(v) / 255.0) * self.0[c];
        (255.0 * linear_to_srgb(lin.min(1.0))).round() as u8
    }

    /// The largest ratio between a channel's gain here and in `other` (1: the same balance).
    pub fn distance(&self, other: &Self) -> f64 {
        (0..3)
            .map(|c| {
                let r = self.0[c] / other.0[c];
                r.max(1.0 / r)
            })
            .fold(1.0, f64::max)
    }
}

/// A [`WhiteBalance`] tabulated ([`WhiteBalance::lut`]): per channel, each 8-bit level's
/// corrected level.
#[derive(Clone, Debug, PartialEq)]
pub struct BalanceLut([[u8; 256]; 3]);

impl BalanceLut {
    /// `rgb` corrected, as [`WhiteBalance::apply`] corrects it.
    #[inline]
    pub fn apply(&self, rgb: [u8; 3]) -> [u8; 3] {
        [0, 1, 2].map(|c| self.0[c][usize::from(rgb[c])])
    }
}

/// sRGB's decoding, [0, 1] → linear.
fn srgb_to_linear(v: f64) -> f64 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// sRGB's encoding, linear → [0, 1].
fn linear_to_srgb(v: f64) -> f64 {
    if v <= 0.0031308 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

impl ColourTable {
    /// The table of `range`.
    pub fn new(range: &HsvRange) -> Self {
        Self::balanced(range, WhiteBalance::NEUTRAL)
    }

    /// The table of `range` for colours seen through a camera whose white balance `balance`
    /// corrects: a cell is in the table when its colour, corrected, is in the range.
    pub fn balanced(range: &HsvRange, balance: WhiteBalance) -> Self {
        let [table] = Self::balanced_all([*range], balance);
        table
    }

    /// The tables of several ranges through one balance ([`Self::balanced`] of each): each
    /// cell's hue, saturation and value computed once for all of them.
    pub fn balanced_all<const N: usize>(ranges: [HsvRange; N], balance: WhiteBalance) -> [Self; N] {
        let mut bits: [Vec<u64>; N] =
            std::array::from_fn(|_| vec![0u64; LEVELS * LEVELS * LEVELS / 64]);
        // The balance acts on each channel alone: each cell centre's corrected level, once.
        let level: [[f64; LEVELS]; 3] = std::array::from_fn(|c| {
            std::array::from_fn(|i| f64::from(balance.channel(c, (i * 8 + 4) as u8)))
        });
        for r in 0..LEVELS {
            for g in 0..LEVELS {
                for b in 0..LEVELS {
                    let Some(hsv) = Hsv::of(level[0][r], level[1][g], level[2][b]) else {
                        continue;
                    };
                    let i = (r * LEVELS + g) * LEVELS + b;
                    for (range, bits) in ranges.iter().zip(bits.iter_mut()) {
                        if range.holds(&hsv) {
                            bits[i / 64] |= 1 << (i % 64);
                        }
                    }
                }
            }
        }
        bits.map(|bits| Self { bits })
    }

    /// Whether (R, G, B) is a ball's colour.
    #[inline(always)]
    pub fn test(&self, r: u8, g: u8, b: u8) -> bool {
        let i =
            ((usize::from(r >> 3) * LEVELS) + usize::from(g >> 3)) * LEVELS + usize::from(b >> 3);
        self.bits[i / 64] >> (i % 64) & 1 == 1
    }

    /// How many of the 32³ cells are a ball's.
    pub fn count(&self) -> u32 {
        self.bits.iter().map(|w| w.count_ones()).sum()
    }
}

/// Several colours' tables in one: per cell of the 32³ cube the first table holding it, as
/// its index + 1 (0: none), so that one look-up classes a site for several colours at once.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassTable {
    cells: Vec<u8>,
}

impl ClassTable {
    /// The classes of `tables` (at most 255), in their order.
    pub fn new(tables: &[ColourTable]) -> Self {
        let mut cells = vec![0u8; LEVELS * LEVELS * LEVELS];
        // The last table first, so that a cell keeps the first table holding it.
        for (k, table) in tables.iter().enumerate().take(255).rev() {
            for (w, &word) in table.bits.iter().enumerate() {
                let mut word = word;
                while word != 0 {
                    cells[w * 64 + word.trailing_zeros() as usize] = k as u8 + 1;
                    word &= word - 1;
                }
            }
        }
        Self { cells }
    }

    /// The class of (R, G, B): its first table's index + 1, 0 for none.
    #[inline(always)]
    pub fn class(&self, r: u8, g: u8, b: u8) -> u8 {
        let i =
            ((usize::from(r >> 3) * LEVELS) + usize::from(g >> 3)) * LEVELS + usize::from(b >> 3);
        self.cells[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_agrees_with_the_range_on_a_grid_of_colours() {
        let range = HsvRange::default();
        let table = ColourTable::new(&range);
        // Every cell centre exactly; off-centre colours only where no corner of their cell
        // lies on the other side of the range's border.
        let mut checked = 0;
        for r in (0..=255u32).step_by(5) {
            for g in (0..=255u32).step_by(5) {
                for b in (0..=255u32).step_by(5) {
                    let c = [r as u8, g as u8, b as u8];
                    let cell = c.map(|v| v & !7);
                    let corners: Vec<bool> = (0..8)
                        .map(|k| {
                            let pick = |i: usize| cell[i] + if k >> i & 1 == 1 { 7 } else { 0 };
                            range.contains([pick(0), pick(1), pick(2)])
                        })
                        .collect();
                    if corners.iter().all(|&x| x == corners[0]) {
                        assert_eq!(table.test(c[0], c[1], c[2]), corners[0], "{c:?}");
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 100_000, "{checked}");
    }

    #[test]
    fn orange_is_a_balls_colour_and_its_neighbours_are_not() {
        let table = ColourTable::new(&HsvRange::default());
        // The renderer's ball, sunlit and shaded; a dusk-lit one.
        for c in [[237, 149, 56], [120, 70, 20], [90, 40, 12]] {
            assert!(table.test(c[0], c[1], c[2]), "{c:?}");
        }
        // Red, yellow, white, gray, brown soil, skin-like low saturation, grass, sky.
        for c in [
            [220, 30, 30],
            [230, 220, 40],
            [250, 250, 250],
            [128, 128, 128],
            [120, 100, 80],
            [200, 160, 140],
            [60, 140, 40],
            [90, 140, 220],
        ] {
            assert!(!table.test(c[0], c[1], c[2]), "{c:?}");
        }
        assert!(table.count() > 0 && table.count() < 32 * 32 * 32 / 10);
    }

    #[test]
    fn the_option_parses_and_checks() {
        let r = HsvRange::parse("350, 20, 0.5, 0.2").unwrap();
        assert_eq!(r.hue_deg, (350.0, 20.0));
        assert!(r.contains([220, 30, 40]), "a red through 0");
        for bad in [
            "",
            "1,2,3",
            "10,40,1.5,0.2",
            "10,400,0.5,0.2",
            "a,b,c,d",
            "1,2,3,4,5",
        ] {
            assert!(HsvRange::parse(bad).is_none(), "{bad}");
        }
    }

    #[test]
    fn a_tabulated_balance_corrects_every_level_as_the_balance_does() {
        for b in [
            WhiteBalance::NEUTRAL,
            WhiteBalance::from_white([250.0, 205.0, 150.0]).unwrap(),
            WhiteBalance::from_white([160.0, 190.0, 240.0]).unwrap(),
        ] {
            let lut = b.lut();
            for v in 0..=255u8 {
                for rgb in [
                    [v, 0, 0],
                    [0, v, 0],
                    [0, 0, v],
                    [v, v, v],
                    [v, 255 - v, v / 2],
                ] {
                    assert_eq!(lut.apply(rgb), b.apply(rgb), "{b:?} {rgb:?}");
                }
            }
        }
    }

    #[test]
    fn a_white_balance_makes_its_white_gray_and_its_table_follows_it() {
        // Paper under warm light: its white read (250, 205, 150).
        let b = WhiteBalance::from_white([250.0, 205.0, 150.0]).unwrap();
        let [r, g, bl] = b.apply([250, 205, 150]).map(i32::from);
        assert!((r - g).abs() <= 2 && (g - bl).abs() <= 2, "{r} {g} {bl}");
        assert_eq!(
            WhiteBalance::NEUTRAL.apply([250, 205, 150]),
            [250, 205, 150]
        );
        assert!(b.distance(&WhiteBalance::NEUTRAL) > 1.5 && b.distance(&b) == 1.0);
        assert!(WhiteBalance::from_white([250.0, 205.0, 0.0]).is_none());
        // That paper is orange to a neutral table of oranges, and no colour to the balanced
        // one.
        let orange = HsvRange {
            hue_deg: (20.0, 45.0),
            min_saturation: 0.35,
            min_value: 0.15,
        };
        assert!(ColourTable::new(&orange).test(250, 205, 150));
        assert!(!ColourTable::balanced(&orange, b).test(250, 205, 150));
        let blue = HsvRange {
            hue_deg: (195.0, 260.0),
            min_saturation: 0.4,
            min_value: 0.15,
        };
        assert_eq!(
            ColourTable::balanced(&blue, WhiteBalance::NEUTRAL),
            ColourTable::new(&blue)
        );
    }

    /// The HSV test written plainly, in one function with `rem_euclid` (as the tables were
    /// built before one cell's hue, saturation and value served all of them): the reference
    /// the tables and [`HsvRange::contains`] must equal, bit for bit.
    fn contains_plainly(range: &HsvRange, rgb: [u8; 3]) -> bool {
        let [r, g, b] = rgb.map(f64::from);
        let max = r.max(g).max(b);
        let min = r.min(g).min(b);
        if max <= 0.0 || max / 255.0 < range.min_value {
            return false;
        }
        if (max - min) / max < range.min_saturation || max == min {
            return false;
        }
        let d = max - min;
        let h = if max == r {
            60.0 * ((g - b) / d)
        } else if max == g {
            60.0 * ((b - r) / d + 2.0)
        } else {
            60.0 * ((r - g) / d + 4.0)
        }
        .rem_euclid(360.0);
        let (h0, h1) = range.hue_deg;
        if h0 <= h1 {
            (h0..=h1).contains(&h)
        } else {
            h >= h0 || h <= h1
        }
    }

    #[test]
    fn the_tables_and_the_shared_hsv_equal_the_plain_hsv_test() {
        let range = |h0, h1, min_saturation, min_value| HsvRange {
            hue_deg: (h0, h1),
            min_saturation,
            min_value,
        };
        let ranges = [
            HsvRange::default(),
            // Wrapping through red, hue bounds at sector edges, every colour of value.
            range(340.0, 20.0, 0.3, 0.0),
            range(0.0, 360.0, 0.0, 0.0),
            range(60.0, 180.0, 1.0, 1.0),
            range(195.0, 260.0, 0.4, 0.15),
        ];
        let balances = [
            WhiteBalance::NEUTRAL,
            WhiteBalance::from_white([250.0, 205.0, 150.0]).unwrap(),
            WhiteBalance::from_white([180.0, 200.0, 240.0]).unwrap(),
        ];
        for range in &ranges {
            // Every colour with levels a multiple of 3 (0 and 255 among them) or 254: the
            // grays and the extremes in.
            let levels: Vec<u8> = (0..=255u8).step_by(3).chain([254]).collect();
            for &r in &levels {
                for &g in &levels {
                    for &b in &levels {
                        assert_eq!(
                            range.contains([r, g, b]),
                            contains_plainly(range, [r, g, b]),
                            "{range:?} {r} {g} {b}"
                        );
                    }
                }
            }
            // The tables, cell by cell, against the plain test of each corrected centre.
            let mut tables = Vec::new();
            for balance in balances {
                let table = ColourTable::balanced(range, balance);
                for r in 0..LEVELS {
                    for g in 0..LEVELS {
                        for b in 0..LEVELS {
                            let centre = [r, g, b].map(|v| (v * 8 + 4) as u8);
                            let corrected = balance.apply(centre);
                            assert_eq!(
                                table.test(centre[0], centre[1], centre[2]),
                                contains_plainly(range, corrected),
                                "{range:?} {balance:?} {centre:?}"
                            );
                        }
                    }
                }
                tables.push(table);
            }
            // The class table: each cell the first table holding it.
            let classes = ClassTable::new(&tables);
            for i in 0..LEVELS * LEVELS * LEVELS {
                let [r, g, b] = [i / (LEVELS * LEVELS), i / LEVELS % LEVELS, i % LEVELS]
                    .map(|v| (v << 3) as u8);
                let first = tables.iter().position(|t| t.test(r, g, b));
                assert_eq!(classes.class(r, g, b), first.map_or(0, |k| k as u8 + 1));
            }
        }
    }
}
