//! The real-ground scenarios' clutter: what lies about a real landing site and what detectors
//! mistake for markers. Posters of nested circles and ellipses, a ring with four equal dots and
//! its inverted print (the concentric marker's and its replica's look-alikes), a chessboard,
//! polka dots, printed text, a dartboard of sectors, a dark phone with a bright logo (a black
//! square with a white mark), prints of photographs; and small objects: coins, bottle caps,
//! table-tennis and tennis balls.
//!
//! Everything is placed by a seed around the marker, none of it over the marker or within its
//! reach; prints lie in ground coordinates (a marker slid over the ground leaves them in place),
//! objects in the marker frame (the scenarios that move the marker have none).

use std::sync::Arc;

use super::points::{Ball, Dot, Led, PointObjects};
use super::texture::MipMap;
use super::Decal;
use crate::image::GrayImage;
use crate::markers::render_print;
use crate::random::SplitMix64;

/// Texels per side of a clutter print.
const PRINT_PX: usize = 512;

/// The printed look-alikes and other prints, as textures (before placement).
pub fn clutter_prints() -> Vec<(&'static str, GrayImage)> {
    let radius = |x: f64, y: f64| (x * x + y * y).sqrt();
    let px = PRINT_PX;
    let target = render_print(px, 1.0, |x, y| {
        let r = radius(x, y);
        !(r < 0.45 && ((r / 0.075) as i64) % 2 == 0)
    });
    let ellipses = render_print(px, 1.0, |x, y| {
        let e = radius(x / 0.45, y / 0.3);
        let f = radius((x - 0.05) / 0.2, (y + 0.02) / 0.13);
        !((0.85..=1.0).contains(&e) || (0.55..=0.7).contains(&f) || f < 0.3)
    });
    // Ring, centre and four equal dots: the concentric marker without its size pattern.
    let ring4 = render_print(px, 1.0, |x, y| {
        let r = radius(x, y);
        let dot = [(0.18, 0.18), (-0.18, 0.18), (-0.18, -0.18), (0.18, -0.18)]
            .iter()
            .any(|(cx, cy)| radius(x - cx, y - cy) < 0.06);
        !((0.36..=0.44).contains(&r) || r < 0.1 || dot)
    });
    // The same inverted: a black disc with a white ring and white dots (the replica's look).
    let ring4_inverted = GrayImage::from_fn(px, px, |c, r| 255 - ring4.view().at(c, r));
    let chessboard = render_print(px, 1.0, |x, y| {
        let inside = x.abs() <= 0.405 && y.abs() <= 0.315;
        let (i, j) = ((x / 0.09).floor() as i64, (y / 0.09).floor() as i64);
        !(inside && (i + j).rem_euclid(2) == 0)
    });
    let polka = render_print(px, 1.0, |x, y| {
        let (i, j) = ((x / 0.125).floor(), (y / 0.125).floor());
        let h = cell_hash(i as i64, j as i64);
        let rad = 0.015 + 0.04 * unit(h);
        let (cx, cy) = (
            (i + 0.3 + 0.4 * unit(h >> 20)) * 0.125,
            (j + 0.3 + 0.4 * unit(h >> 40)) * 0.125,
        );
        !(x.abs() < 0.45 && y.abs() < 0.45 && radius(x - cx, y - cy) < rad)
    });
    let text = render_print(px, 1.0, |x, y| {
        let line = ((y + 0.5) / 0.055).floor();
        let in_line = (y + 0.5) / 0.055 - line < 0.45;
        let word = ((x + 0.5) / 0.09 + 0.37 * line).floor();
        let gap = unit(cell_hash(word as i64, line as i64)) < 0.22;
        !(x.abs() < 0.42 && y.abs() < 0.42 && in_line && !gap)
    });
    let dartboard = render_print(px, 1.0, |x, y| {
        let r = radius(x, y);
        let sector = ((y.atan2(x) + std::f64::consts::PI) / (std::f64::consts::TAU / 12.0)) as i64;
        let band = r > 0.3 && r < 0.34;
        !(r < 0.45 && ((sector % 2 == 0) != band))
    });
    // A phone face down on the ground: a dark slab with a bright logo, a gray surround.
    let phone = GrayImage::from_fn(px, px, |c, r| {
        let (x, y) = (c as f64 / px as f64 - 0.5, 0.5 - r as f64 / px as f64);
        if x.abs() < 0.16 && y.abs() < 0.33 {
            if (x - 0.05).abs() < 0.045 && (y - 0.2).abs() < 0.045 {
                235
            } else {
                25
            }
        } else {
            120
        }
    });
    vec![
        ("target", target),
        ("ellipses", ellipses),
        ("ring4", ring4),
        ("ring4-inverted", ring4_inverted),
        ("chessboard", chessboard),
        ("polka", polka),
        ("text", text),
        ("dartboard", dartboard),
        ("phone", phone),
    ]
}

/// Scatters `prints` (textures, each with a side in metres) and `photos` (printed photographs)
/// around a marker of side `marker_side_m`, from `near` to `far` metres from its centre.
pub fn place_prints(
    prints: &[(Arc<MipMap>, f64)],
    marker_side_m: f64,
    (near, far): (f64, f64),
    seed: u64,
) -> Vec<Decal> {
    let mut rng = SplitMix64::new(seed ^ 0xC1A7_7E55);
    let mut placed: Vec<Decal> = Vec::new();
    for (texture, side) in prints {
        // Away from the marker and from the prints already down (a few tries, then anywhere
        // clear of the marker).
        let clear_of_marker = 0.75 * marker_side_m + 0.75 * side;
        let mut at = (0.0, 0.0);
        for attempt in 0..24 {
            let r = rng.range(near.max(clear_of_marker), far.max(clear_of_marker + 0.1));
            let a = rng.range(0.0, std::f64::consts::TAU);
            at = (r * a.cos(), r * a.sin());
            let free = placed.iter().all(|d| {
                let gap = 0.75 * (d.side_m + side);
                (d.center_m.0 - at.0).abs() > gap || (d.center_m.1 - at.1).abs() > gap
            });
            if free || attempt == 23 {
                break;
            }
        }
        placed.push(Decal {
            texture: texture.clone(),
            center_m: at,
            side_m: *side,
            angle_rad: rng.range(0.0, std::f64::consts::TAU),
        });
    }
    placed
}

/// Small objects strewn around the marker (marker frame), from `near` to `far` metres: coins,
/// bottle caps, table-tennis balls and a tennis ball.
pub fn clutter_objects(marker_side_m: f64, (near, far): (f64, f64), seed: u64) -> PointObjects {
    let mut rng = SplitMix64::new(seed ^ 0x00B1_EC75);
    let near = near.max(0.75 * marker_side_m + 0.1);
    let spot = |rng: &mut SplitMix64| {
        let r = rng.range(near, far.max(near + 0.1));
        let a = rng.range(0.0, std::f64::consts::TAU);
        (r * a.cos(), r * a.sin())
    };
    let mut objects = PointObjects::default();
    for _ in 0..16 {
        let at = spot(&mut rng);
        let shine = rng.range(0.35, 0.7);
        objects.dots.push(Dot {
            center_m: at,
            radius_m: rng.range(0.009, 0.014),
            albedo: [shine, 0.92 * shine, 0.7 * shine],
        });
    }
    const CAPS: [[f64; 3]; 4] = [
        [0.55, 0.04, 0.03],
        [0.04, 0.08, 0.5],
        [0.06, 0.4, 0.08],
        [0.8, 0.8, 0.78],
    ];
    for k in 0..8 {
        let at = spot(&mut rng);
        objects.dots.push(Dot {
            center_m: at,
            radius_m: 0.015,
            albedo: CAPS[k % CAPS.len()],
        });
    }
    for _ in 0..3 {
        let at = spot(&mut rng);
        objects.balls.push(Ball {
            center_m: at,
            radius_m: 0.02,
            albedo: [0.85, 0.30, 0.04],
        });
    }
    let at = spot(&mut rng);
    objects.balls.push(Ball {
        center_m: at,
        radius_m: 0.033,
        albedo: [0.55, 0.7, 0.1],
    });
    objects
}

fn cell_hash(i: i64, j: i64) -> u64 {
    let mut z = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (j as u64).rotate_left(32);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn unit(h: u64) -> f64 {
    (h & 0xF_FFFF) as f64 / 1_048_576.0
}

/// Bright things that are not the LED pattern, for the `leds` family's false positives
/// (marker frame, around a pattern on a board of side `side_m`): a ceiling fixture of four
/// lamps on a 0.6 × 0.4 m rectangle, a pair of headlights, two single lamps, a decoy of
/// four lamps laid out as the pattern 1.3 times larger with its fourth lamp mirrored (its
/// triangle fits, the fourth does not), and by `daylight` six sunlit glints (small, as
/// bright as a few sheets of paper). Lamps shine by day and night alike.
pub fn lamp_distractors(side_m: f64, daylight: bool, seed: u64) -> Vec<Led> {
    let mut rng = SplitMix64::new(seed ^ 0x1A3B_5C7D);
    let lamp = |x: f64, y: f64, radius_m: f64, radiance: f64| Led {
        position_m: [x, y, 0.01],
        radius_m,
        radiance,
        colour: [1.0; 3],
    };
    let away = |rng: &mut SplitMix64, near: f64, far: f64| {
        let r = rng.range(near, far);
        let a = rng.range(0.0, std::f64::consts::TAU);
        (r * a.cos(), r * a.sin())
    };
    let near = 0.75 * side_m + 0.4;
    let mut out = Vec::new();
    // The fixture.
    let (cx, cy) = away(&mut rng, near + 0.5, near + 2.0);
    let turn = rng.range(0.0, std::f64::consts::TAU);
    for (dx, dy) in [(-0.3, -0.2), (0.3, -0.2), (0.3, 0.2), (-0.3, 0.2)] {
        let (s, c) = f64::sin_cos(turn);
        out.push(lamp(
            cx + c * dx - s * dy,
            cy + s * dx + c * dy,
            0.01,
            150.0,
        ));
    }
    // Headlights.
    let (hx, hy) = away(&mut rng, near + 0.5, near + 2.5);
    let turn = rng.range(0.0, std::f64::consts::TAU);
    for d in [-0.6, 0.6] {
        out.push(lamp(hx + d * turn.cos(), hy + d * turn.sin(), 0.02, 200.0));
    }
    for _ in 0..2 {
        let (x, y) = away(&mut rng, near, near + 3.0);
        let r = rng.range(0.005, 0.02);
        out.push(lamp(x, y, r, rng.range(50.0, 300.0)));
    }
    // The decoy: the pattern's L, M, R scaled by 1.3, its V mirrored across the axis.
    let (ox, oy) = away(&mut rng, near + 0.8, near + 2.0);
    let turn = rng.range(0.0, std::f64::consts::TAU);
    let u = crate::markers::leds::UNIT * side_m * 1.3;
    let [l, m, r, v] = crate::markers::leds::LAYOUT;
    for (x, y) in [l, m, r, (-v.0, v.1)] {
        let (s, c) = f64::sin_cos(turn);
        let (x, y) = (x * u, y * u);
        out.push(lamp(ox + c * x - s * y, oy + s * x + c * y, 0.0025, 300.0));
    }
    if daylight {
        for _ in 0..6 {
            let (x, y) = away(&mut rng, near, near + 3.0);
            out.push(lamp(x, y, rng.range(0.002, 0.006), rng.range(5.0, 30.0)));
        }
    }
    out
}

/// Orange things that are not the `balls` pattern, for its false-positive tests (marker frame,
/// round a board of side `side_m`): a single table-tennis ball, three in a row, two traffic
/// cones seen from above (orange discs 13 cm in radius), six autumn leaves (each two or three
/// overlapping discs of an orange-brown, an elongated blob), and a decoy of four balls laid
/// out as the pattern 1.3 times larger with its fourth mirrored.
pub fn orange_distractors(side_m: f64, seed: u64) -> PointObjects {
    let mut rng = SplitMix64::new(seed ^ 0x0000_FA11_5EED);
    let orange = [0.85, 0.30, 0.04];
    let ball = |x: f64, y: f64| Ball {
        center_m: (x, y),
        radius_m: 0.02,
        albedo: orange,
    };
    let away = |rng: &mut SplitMix64, near: f64, far: f64| {
        let r = rng.range(near, far);
        let a = rng.range(0.0, std::f64::consts::TAU);
        (r * a.cos(), r * a.sin())
    };
    let near = 0.75 * side_m + 0.3;
    let mut out = PointObjects::default();
    let (x, y) = away(&mut rng, near, near + 1.5);
    out.balls.push(ball(x, y));
    let (x, y) = away(&mut rng, near, near + 1.5);
    let turn = rng.range(0.0, std::f64::consts::TAU);
    for k in -1..=1 {
        let d = 0.15 * f64::from(k);
        out.balls.push(ball(x + d * turn.cos(), y + d * turn.sin()));
    }
    for _ in 0..2 {
        let (x, y) = away(&mut rng, near + 0.3, near + 2.0);
        out.dots.push(Dot {
            center_m: (x, y),
            radius_m: 0.13,
            albedo: [0.90, 0.28, 0.03],
        });
    }
    for _ in 0..6 {
        let (x, y) = away(&mut rng, near, near + 2.0);
        let turn = rng.range(0.0, std::f64::consts::TAU);
        let r = rng.range(0.015, 0.03);
        let albedo = [
            rng.range(0.5, 0.8),
            rng.range(0.18, 0.3),
            rng.range(0.02, 0.06),
        ];
        for k in 0..rng.below(2) + 2 {
            let d = 1.2 * r * k as f64;
            out.dots.push(Dot {
                center_m: (x + d * turn.cos(), y + d * turn.sin()),
                radius_m: r,
                albedo,
            });
        }
    }
    // The decoy: the pattern's L, M, R scaled by 1.3, its V mirrored across the axis.
    let (ox, oy) = away(&mut rng, near + 0.8, near + 2.0);
    let turn = rng.range(0.0, std::f64::consts::TAU);
    let u = crate::markers::quartet::UNIT * side_m * 1.3;
    let [l, m, r, v] = crate::markers::quartet::LAYOUT;
    for (x, y) in [l, m, r, (-v.0, v.1)] {
        let (s, c) = f64::sin_cos(turn);
        let (x, y) = (x * u, y * u);
        out.balls.push(ball(ox + c * x - s * y, oy + s * x + c * y));
    }
    out
}

/// Coloured things that are not the `dots` sheet, for its false-positive tests (marker frame,
/// round a sheet of side `side_m`), each colour one of the sheet's: a round white mat with a
/// 4×4 grid of dots, a row of each colour (a game mat: one dot of each colour wherever four
/// rows are taken); a white poster of 14 dots of the four colours strewn at random; the sheet
/// printed mirrored (its colours in the other cyclic order), on white; the four colours in a
/// row on a white strip; four bottle caps of the four colours in a square on the bare ground.
/// The white papers are discs of paper (listed after the dots on them, which the renderer
/// draws first).
pub fn dot_distractors(side_m: f64, seed: u64) -> PointObjects {
    use crate::markers::dots::{DotLayout, ALBEDO};
    let mut rng = SplitMix64::new(seed ^ 0x000D_0751_5EED);
    let paper = [0.85, 0.85, 0.85];
    let away = |rng: &mut SplitMix64, near: f64, far: f64| {
        let r = rng.range(near, far);
        let a = rng.range(0.0, std::f64::consts::TAU);
        (r * a.cos(), r * a.sin())
    };
    let near = 0.75 * side_m + 0.5;
    let mut out = PointObjects::default();
    let on_paper = |out: &mut PointObjects, centre: (f64, f64), radius: f64, dots: &[Dot]| {
        out.dots.extend_from_slice(dots);
        out.dots.push(Dot {
            center_m: centre,
            radius_m: radius,
            albedo: paper,
        });
    };
    let dot = |(x, y): (f64, f64), radius_m: f64, k: usize| Dot {
        center_m: (x, y),
        radius_m,
        albedo: ALBEDO[k % 4],
    };
    let turned = |(ox, oy): (f64, f64), turn: f64, (x, y): (f64, f64)| {
        let (s, c) = turn.sin_cos();
        (ox + c * x - s * y, oy + s * x + c * y)
    };
    // The game mat: 4 rows of 4, 0.16 m apart, dots of 0.05 m.
    let at = away(&mut rng, near + 0.7, near + 2.0);
    let turn = rng.range(0.0, std::f64::consts::TAU);
    let mut mat = Vec::new();
    for row in 0..4 {
        for col in 0..4 {
            let p = (0.16 * (col as f64 - 1.5), 0.16 * (row as f64 - 1.5));
            mat.push(dot(turned(at, turn, p), 0.05, row));
        }
    }
    on_paper(&mut out, at, 0.48, &mat);
    // The polka poster.
    let at = away(&mut rng, near + 0.4, near + 2.0);
    let poster: Vec<Dot> = (0..14)
        .map(|k| {
            let (r, a) = (rng.range(0.0, 0.3), rng.range(0.0, std::f64::consts::TAU));
            dot(
                (at.0 + r * a.cos(), at.1 + r * a.sin()),
                rng.range(0.012, 0.035),
                k,
            )
        })
        .collect();
    on_paper(&mut out, at, 0.36, &poster);
    // The mirrored sheet, the strip and the caps.
    let layout = DotLayout { side_m };
    let at = away(&mut rng, near, near + 1.5);
    let turn = rng.range(0.0, std::f64::consts::TAU);
    let mirrored: Vec<Dot> = layout
        .centers_m()
        .iter()
        .enumerate()
        .map(|(k, c)| dot(turned(at, turn, (-c.x, c.y)), layout.dot_radius_m(), k))
        .collect();
    on_paper(&mut out, at, 0.6 * side_m, &mirrored);
    let at = away(&mut rng, near, near + 1.5);
    let turn = rng.range(0.0, std::f64::consts::TAU);
    let strip: Vec<Dot> = (0..4)
        .map(|k| dot(turned(at, turn, (0.08 * (k as f64 - 1.5), 0.0)), 0.02, k))
        .collect();
    on_paper(&mut out, at, 0.18, &strip);
    let at = away(&mut rng, near, near + 1.5);
    let turn = rng.range(0.0, std::f64::consts::TAU);
    for (k, c) in layout.centers_m().iter().enumerate() {
        let p = turned(at, turn, (c.x * 0.13 / 0.126, c.y * 0.13 / 0.126));
        out.dots.push(dot(p, 0.02, k));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prints_and_objects_keep_clear_of_the_marker() {
        let prints: Vec<(Arc<MipMap>, f64)> = clutter_prints()
            .into_iter()
            .map(|(_, img)| (Arc::new(MipMap::from_print(&img)), 0.6))
            .collect();
        assert_eq!(prints.len(), 9);
        let decals = place_prints(&prints, 1.0, (1.2, 7.0), 11);
        assert_eq!(decals.len(), prints.len());
        for d in &decals {
            let r = d.center_m.0.hypot(d.center_m.1);
            // A rotated print's corner reaches 0.71 side from its centre; the marker's 0.71.
            assert!(
                (0.75 + 0.75 * 0.6 - 1e-9..=7.0 + 1e-9).contains(&r),
                "print at {r} m"
            );
        }
        let again = place_prints(&prints, 1.0, (1.2, 7.0), 11);
        assert!(decals
            .iter()
            .zip(&again)
            .all(|(a, b)| a.center_m == b.center_m));
        let objects = clutter_objects(1.0, (1.2, 7.0), 11);
        assert_eq!((objects.dots.len(), objects.balls.len()), (24, 4));
        for (x, y) in objects
            .dots
            .iter()
            .map(|d| d.center_m)
            .chain(objects.balls.iter().map(|b| b.center_m))
        {
            assert!(x.hypot(y) >= 0.85, "an object at {x}, {y} on the marker");
        }
    }
}
