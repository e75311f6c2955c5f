//! Paper 002's perspective-three-point solver for an isosceles triangle (§4.1.2).
//!
//! Three points L, M, R with |ML| = |MR| (the apex M), seen along three viewing rays l, m, r
//! from the camera centre P. With α = ∠(l, r), m′ the projection of m onto the plane of l and
//! r, β = ∠(m′, r) and γ = ∠(m′, m):
//!
//! 1. An intermediate frame: origin O halfway between L and R, y through R, the x, y-plane
//!    through L, R and P, x such that P_x ≥ 0. By the inscribed angle theorem P lies on the
//!    circle k of centre C = (y_R / tan α, 0, 0) and radius ρ = d(C, R).
//! 2. The line through P along m′ meets k again at B, the same point wherever P is on k (the
//!    inscribed angle theorem again): R turned about C by 2β.
//! 3. M lies in the x, z-plane on the circle of radius r_w (the triangle's height) about O,
//!    z_M² = r_w² − x_M² (eq. 1); and above its foot M′ = (x_M, 0, 0) on m:
//!    z_M = d(P, M′)·tan γ (eq. 2), where P is the second intersection of the line B M′ with
//!    k. Equating and squaring gives the quartic c₄x⁴ + c₃x³ + c₂x² + c₁x + c₀ = 0 in
//!    x = x_M − x_C (eq. 3), with v = x_C² − r_w², B² = x_B² + y_B² = ρ² (B taken about C):
//!    c₄ = tan²γ + 1, c₃ = 2(x_C − x_B), c₂ = v + (1 − 2tan²γ)B² − 4x_C·x_B,
//!    c₁ = 2(x_C·B² − v·x_B), c₀ = v·B² + tan²γ·(B²)².
//!    (The paper prints (1 − 2x_C²) in c₂; expanding eq. 1 = eq. 2 gives (1 − 2tan²γ), which
//!    is what the tests confirm.)
//! 4. The roots: the paper takes the largest only, found by Newton's method; here every root
//!    in the feasible interval |x_M| ≤ r_w, largest first (the operating range of a landing
//!    camera, which looks down at any yaw and tilt, does not exclude the others: the plane's
//!    two poses are two of them). Ferrari's closed form gives them all at once and Newton's
//!    method on the quartic polishes each (one or two steps). The unknown is x_M itself rather
//!    than the paper's x = x_M − x_C: the same polynomial shifted, which far away (x_C grows as
//!    1/α) keeps the root that the shifted form loses to cancellation. Back substitution gives
//!    M′, P (the second intersection of the line B M′ with k) and z_M, and P goes to the
//!    pattern's frame by the rotation about y by ε = atan2(z_M, x_M), which takes M onto the
//!    pattern's own axis ((cos ε, sin ε) = (x_M, z_M)/r_w: no trigonometry).
//!    Near misses: seen straight on, the plane's two poses merge into a double root, which
//!    noise splits into a complex pair; its real part is kept as an approximate solution
//!    ([`IsoscelesSolutions::iter_with_near_miss`]) for the fourth point and LM to settle.
//! 5. The orientation from P: the rays' directions in the camera and the points' directions
//!    from P in the marker frame (two vectors fix a rotation; the triad is built on the points
//!    at the distances the geometry gives).
//!
//! |z_M| comes from eq. 1 and its sign from γ; P must lie on the x ≥ 0 side with B and M′
//! ahead of it along m′ (M′ may lie outside k, beyond B). No heap, no trigonometry beyond the
//! resolvent cubic's: the solutions come back in a fixed array. `cargo bench --bench pose --
//! p3p_` times it against the general solver of [`crate::pose::p3p`] on the same points.

use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};

use crate::geometry::MarkerToCamera;

/// An isosceles triangle L, M, R (apex M) in the marker frame, with what the solver derives
/// from it once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IsoscelesTriangle {
    points: [Vector3<f64>; 3],
    /// Half the base |LR|/2, metres.
    half_base: f64,
    /// The height r_w = |MO| over the half base (the solver works in units of the half base).
    height: f64,
    /// The pattern frame F (origin O, x toward M, y toward R, z = x × y) in marker
    /// coordinates: columns x̂_F, ŷ_F, ẑ_F.
    frame: Matrix3<f64>,
    origin: Vector3<f64>,
}

/// Relative tolerance on |ML| = |MR| for [`IsoscelesTriangle::new`].
pub const ISOSCELES_TOL: f64 = 1e-9;

impl IsoscelesTriangle {
    /// The triangle with base L, R and apex M; `None` when |ML| ≠ |MR| (relative
    /// [`ISOSCELES_TOL`]) or it is degenerate.
    pub fn new(l: Vector3<f64>, m: Vector3<f64>, r: Vector3<f64>) -> Option<Self> {
        let (ml, mr) = ((m - l).norm(), (m - r).norm());
        if !(ml > 0.0) || (ml - mr).abs() > ISOSCELES_TOL * ml {
            return None;
        }
        let origin = (l + r) / 2.0;
        let half_base = (r - l).norm() / 2.0;
        let y = (r - l).try_normalize(1e-12)?;
        let to_m = m - origin;
        let x = (to_m - y * y.dot(&to_m)).try_normalize(1e-12 * ml)?;
        let height = to_m.norm() / half_base;
        let z = x.cross(&y);
        (half_base > 0.0 && height.is_finite()).then_some(Self {
            points: [l, m, r],
            half_base,
            height,
            frame: Matrix3::from_columns(&[x, y, z]),
            origin,
        })
    }

    /// L, M and R.
    pub fn points(&self) -> &[Vector3<f64>; 3] {
        &self.points
    }

    /// Every pose that maps L, M, R onto the rays `l`, `m`, `r` (camera frame, any length),
    /// the largest root of the quartic first (the paper's choice); at most four. Empty when
    /// the rays are degenerate (parallel, not finite).
    pub fn solve(
        &self,
        l: &Vector3<f64>,
        m: &Vector3<f64>,
        r: &Vector3<f64>,
    ) -> IsoscelesSolutions {
        let mut out = IsoscelesSolutions::default();
        let (Some(l), Some(m), Some(r)) = (
            l.try_normalize(1e-300),
            m.try_normalize(1e-300),
            r.try_normalize(1e-300),
        ) else {
            return out;
        };
        // The plane of l and r: e1 along r, e2 toward l; its normal e3 is the intermediate z.
        let cos_a = l.dot(&r);
        let e2 = l - r * cos_a;
        let sin_a = e2.norm();
        if !(sin_a > 1e-12) {
            return out;
        }
        let e2 = e2 / sin_a;
        let e3 = r.cross(&e2);
        let (m1, m2, m3) = (m.dot(&r), m.dot(&e2), m.dot(&e3));
        let m_in_plane = (m1 * m1 + m2 * m2).sqrt();
        if !(m_in_plane > 1e-12) {
            return out;
        }
        // cos 2β and sin 2β from m′ itself (β = atan2(m₂, m₁)), without trigonometry.
        let n2 = m_in_plane * m_in_plane;
        let (cos_2b, sin_2b) = ((m1 * m1 - m2 * m2) / n2, 2.0 * m1 * m2 / n2);
        let tan_g = m3 / m_in_plane;

        // Units of the half base: L = (0, −1), R = (0, 1).
        let x_c = cos_a / sin_a;
        let rw = self.height;
        // R about C is (−x_C, 1) = ρ(−cos α, sin α); B is R turned by 2β toward L.
        let (x_b, y_b) = (-x_c * cos_2b - sin_2b, -x_c * sin_2b + cos_2b);
        let c = quartic_in_x_m(tan_g * tan_g, x_c, x_b, y_b, rw);
        let mut roots = [(0.0, false); 4];
        let n = quartic_roots_in(&c, -rw, rw, &mut roots);
        let b_abs = Vector2::new(x_c + x_b, y_b);
        for &(x_m, near_miss) in &roots[..n] {
            // P: the second intersection of the line B M′ with k (C at (x_C, 0)).
            let foot = Vector2::new(x_m, 0.0);
            let bm = foot - b_abs;
            let bm2 = bm.norm_squared();
            if !(bm2 > 1e-24) {
                continue;
            }
            let bc = b_abs - Vector2::new(x_c, 0.0);
            let t = -2.0 * bc.dot(&bm) / bm2;
            let p_abs = b_abs + bm * t;
            // P on the x ≥ 0 side, and B and M′ ahead of it along m′.
            if p_abs.x < 0.0 || (foot - p_abs).dot(&(b_abs - p_abs)) <= 0.0 {
                continue;
            }
            // |z_M| from eq. 1 (exact for a root; for a near miss it keeps the triangle's
            // shape), its sign that of γ (eq. 2).
            let z_m = (rw * rw - x_m * x_m).max(0.0).sqrt().copysign(tan_g);
            // To the pattern frame F: the rotation about y by ε = atan2(z_M, x_M).
            let (ce, se) = (x_m / rw, z_m / rw);
            let p_i = Vector3::new(p_abs.x, p_abs.y, 0.0);
            let p_f = Vector3::new(ce * p_i.x + se * p_i.z, p_i.y, -se * p_i.x + ce * p_i.z);
            let p_marker = self.origin + self.frame * (p_f * self.half_base);
            if let Some(pose) = self.orientation(&p_marker, [&l, &m, &r]) {
                out.push(pose, near_miss);
            }
        }
        out
    }

    /// The pose with camera centre `p` (marker frame): the rotation taking the points'
    /// directions from `p` onto the rays (a triad on the points at their distances from `p`).
    fn orientation(&self, p: &Vector3<f64>, rays: [&Vector3<f64>; 3]) -> Option<MarkerToCamera> {
        let [l, m, r] = self.points;
        let q = [
            rays[0] * (l - p).norm(),
            rays[1] * (m - p).norm(),
            rays[2] * (r - p).norm(),
        ];
        let triad = |a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>| {
            let e1 = (c - a).try_normalize(1e-300)?;
            let mid = (a + c) / 2.0;
            let w = b - mid;
            let e2 = (w - e1 * e1.dot(&w)).try_normalize(1e-300)?;
            Some(Matrix3::from_columns(&[e1, e2, e1.cross(&e2)]))
        };
        let marker = triad(&l, &m, &r)?;
        let camera = triad(&q[0], &q[1], &q[2])?;
        let rotation = Rotation3::from_matrix_unchecked(camera * marker.transpose());
        let translation = -(rotation * p);
        translation
            .iter()
            .all(|v| v.is_finite())
            .then_some(MarkerToCamera {
                rotation,
                translation,
            })
    }
}

/// Eq. 3 as the paper writes it (c₂ with tan²γ, see the module docs), in x = x_M − x_C,
/// units of the half base, B about C
/// (B² = x_B² + y_B²); kept to check [`quartic_in_x_m`] against.
#[cfg(test)]
fn paper_eq3(t2: f64, x_c: f64, x_b: f64, y_b: f64, rw: f64) -> [f64; 5] {
    let b2 = x_b * x_b + y_b * y_b;
    let v = x_c * x_c - rw * rw;
    [
        t2 + 1.0,
        2.0 * (x_c - x_b),
        v + (1.0 - 2.0 * t2) * b2 - 4.0 * x_c * x_b,
        2.0 * (x_c * b2 - v * x_b),
        v * b2 + t2 * b2 * b2,
    ]
}

/// Eq. 3's quartic with x_M itself as the unknown (the same polynomial shifted by x_C):
/// (r_w² − x_M²)·|M′B|² = tan²γ·(ρ² − (x_M − x_C)²)², with B = (X_B, Y_B) = C + (x_B, y_B).
/// In units of the half base ρ² − x_C² = 1 and |B|² = 1 + 2x_C·X_B. Far away x_C grows as
/// 1/α (28 half bases at 10 m for the 38 cm pattern) while x_M stays within ±r_w, and the
/// paper's shifted unknown then loses the root to cancellation (centimetres at 10 m); this
/// form keeps it to the bit.
fn quartic_in_x_m(t2: f64, x_c: f64, x_b: f64, y_b: f64, rw: f64) -> [f64; 5] {
    let big_x = x_c + x_b;
    let q = big_x * big_x + y_b * y_b;
    let rw2 = rw * rw;
    [
        t2 + 1.0,
        -4.0 * t2 * x_c - 2.0 * big_x,
        t2 * (4.0 * x_c * x_c - 2.0) - rw2 + q,
        4.0 * t2 * x_c + 2.0 * rw2 * big_x,
        t2 - rw2 * q,
    ]
}

/// Up to four poses from [`IsoscelesTriangle::solve`], held without a heap allocation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct IsoscelesSolutions {
    poses: [Option<MarkerToCamera>; 4],
    near_miss: [bool; 4],
    len: usize,
}

impl IsoscelesSolutions {
    fn push(&mut self, pose: MarkerToCamera, near_miss: bool) {
        if self.len < 4 {
            self.poses[self.len] = Some(pose);
            self.near_miss[self.len] = near_miss;
            self.len += 1;
        }
    }

    /// The poses, the largest root first.
    pub fn iter(&self) -> impl Iterator<Item = &MarkerToCamera> {
        self.poses[..self.len].iter().flatten()
    }

    /// The poses with, for each, whether it comes from a near miss (a complex pair of roots
    /// taken as a double root: approximate, where noise split the two poses of a plane seen
    /// straight on) rather than an exact root.
    pub fn iter_with_near_miss(&self) -> impl Iterator<Item = (&MarkerToCamera, bool)> {
        self.poses[..self.len]
            .iter()
            .flatten()
            .zip(self.near_miss.iter().copied())
    }

    /// How many.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// The real cube root, by Halley's iteration from an estimate off the exponent bits (the
/// library's `cbrt` is a software routine at a fifth of this speed).
fn cbrt(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let a = x.abs();
    // The exponent divided by three: within a few per cent.
    let mut y = f64::from_bits(a.to_bits() / 3 + 0x2A9F_7893_782D_A1CE);
    for _ in 0..3 {
        let y3 = y * y * y;
        y *= (y3 + 2.0 * a) / (2.0 * y3 + a);
    }
    y.copysign(x)
}

/// The largest real root of the monic cubic x³ + a₂x² + a₁x + a₀, closed form (the
/// trigonometric one where there are three, Cardano's where there is one), polished by a
/// Newton step.
fn largest_cubic_root(a2: f64, a1: f64, a0: f64) -> f64 {
    // x = t − a₂/3: t³ + p·t + q = 0.
    let p = a1 - a2 * a2 / 3.0;
    let q = 2.0 * a2 * a2 * a2 / 27.0 - a2 * a1 / 3.0 + a0;
    let shift = -a2 / 3.0;
    let disc = q * q / 4.0 + p * p * p / 27.0;
    let mut x = if disc < 0.0 {
        let r = (-p / 3.0).sqrt();
        let phi = (-q / (2.0 * r * r * r)).clamp(-1.0, 1.0).acos();
        2.0 * r * (phi / 3.0).cos() + shift
    } else {
        let s = disc.sqrt();
        cbrt(-q / 2.0 + s) + cbrt(-q / 2.0 - s) + shift
    };
    let g = (3.0 * x + 2.0 * a2) * x + a1;
    if g.abs() > 1e-300 {
        let step = (((x + a2) * x + a1) * x + a0) / g;
        if step.is_finite() {
            x -= step;
        }
    }
    x
}

/// The real roots of the quartic `c` (c₄ first) in [lo, hi] into `out`, largest first; how
/// many. Ferrari's closed form (the depressed quartic split into two quadratics through the
/// largest root of its resolvent cubic) gives every root at once; each is then polished by
/// Newton's method on the quartic itself (the paper's iteration, from a start that needs one
/// or two steps).
///
/// Near misses: a complex pair whose real part nearly zeroes the quartic (within
/// [`NEAR_MISS`] of the size of its terms) is a double root split by noise; seen straight
/// on, the two poses of a plane merge there and the true pose is that point. It is taken
/// as a root.
fn quartic_roots_in(c: &[f64; 5], lo: f64, hi: f64, out: &mut [(f64, bool); 4]) -> usize {
    let f = |x: f64| (((c[0] * x + c[1]) * x + c[2]) * x + c[3]) * x + c[4];
    let df = |x: f64| ((4.0 * c[0] * x + 3.0 * c[1]) * x + 2.0 * c[2]) * x + c[3];
    let size = |x: f64| {
        let a = x.abs();
        (((c[0].abs() * a + c[1].abs()) * a + c[2].abs()) * a + c[3].abs()) * a + c[4].abs()
    };
    let lead = c[0];
    if !(lead.abs() > 0.0) || !c.iter().all(|v| v.is_finite()) {
        return 0;
    }
    let (b, cc, d, e) = (c[1] / lead, c[2] / lead, c[3] / lead, c[4] / lead);
    // x = y − b/4: y⁴ + p·y² + q·y + r.
    let s = b / 4.0;
    let p = cc - 6.0 * s * s;
    let q = d - 2.0 * cc * s + 8.0 * s * s * s;
    let r = e - d * s + cc * s * s - 3.0 * s * s * s * s;
    // The two quadratics y² + B·y + C.
    let m = largest_cubic_root(p, p * p / 4.0 - r, -q * q / 8.0);
    let quads = if m > 1e-12 * (1.0 + p.abs()) {
        let w = (2.0 * m).sqrt();
        let k = q / (2.0 * w);
        [(-w, p / 2.0 + m + k), (w, p / 2.0 + m - k)]
    } else {
        // q ≈ 0: biquadratic, (y² − u₁)(y² − u₂) with u = (−p ± √(p² − 4r))/2, each factor
        // y² − u = (y − √u)(y + √u): handled below as quadratics in y with B = 0.
        let disc = p * p - 4.0 * r;
        let sq = disc.max(0.0).sqrt();
        [(0.0, (p + sq) / 2.0), (0.0, (p - sq) / 2.0)]
    };
    let mut n = 0;
    let mut push = |x: f64, near_miss: bool, n: &mut usize| {
        // Newton on the quartic.
        let mut x = x;
        for _ in 0..3 {
            let g = df(x);
            if !(g.abs() > 1e-300) {
                break;
            }
            let step = f(x) / g;
            let next = x - step;
            if !next.is_finite() || f(next).abs() > f(x).abs() {
                break;
            }
            x = next;
            if step.abs() <= 1e-15 * (1.0 + x.abs()) {
                break;
            }
        }
        if x >= lo && x <= hi && *n < 4 && !out[..*n].iter().any(|o| (o.0 - x).abs() <= 1e-12) {
            out[*n] = (x, near_miss);
            *n += 1;
        }
    };
    for (bq, cq) in quads {
        let disc = bq * bq - 4.0 * cq;
        if disc >= 0.0 {
            let t = -0.5 * (bq + bq.signum() * disc.sqrt());
            let (y1, y2) = if t != 0.0 { (t, cq / t) } else { (0.0, 0.0) };
            push(y1 - s, false, &mut n);
            push(y2 - s, false, &mut n);
        } else {
            let x = -0.5 * bq - s;
            let imag = 0.5 * (-disc).sqrt();
            if f(x).abs() <= NEAR_MISS * size(x) || imag <= NEAR_MISS_IMAG * (hi - lo) {
                push(x, true, &mut n);
            }
        }
    }
    out[..n].sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
    n
}

/// A complex pair of the quartic's roots whose real part zeroes it within this share of
/// the size of its terms counts as a (double) root...
const NEAR_MISS: f64 = 1e-3;
/// ... and so does one whose imaginary part is within this share of the range searched. A
/// face-on view's double root splits under noise by about the square root of it: a pair
/// 0.03 of the half base off the real axis (f 1.3% of its terms) came from centres within
/// 0.1 px of the truth on a ball pattern 320 px across at 1.3 m (`clutter-real`), whose two
/// true-side solutions were then missing. A pair kept in error is a pose the fourth point
/// and the four points' reprojection reject.
const NEAR_MISS_IMAG: f64 = 0.05;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::p3p::solve_p3p;
    use crate::pose::test_support::pose;
    use proptest::prelude::*;

    /// The leds family's default triangle (L, M, R) and a fourth point, metres.
    fn triangle() -> IsoscelesTriangle {
        IsoscelesTriangle::new(
            Vector3::new(-0.19, 0.0, 0.01),
            Vector3::new(0.0, 0.13, 0.01),
            Vector3::new(0.19, 0.0, 0.01),
        )
        .unwrap()
    }

    fn error(a: &MarkerToCamera, b: &MarkerToCamera) -> f64 {
        (a.translation - b.translation).norm() + a.rotation_error(b)
    }

    fn nearest(sols: &IsoscelesSolutions, truth: &MarkerToCamera) -> f64 {
        sols.iter()
            .map(|s| error(s, truth))
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn cubic_and_quartic_roots_of_known_polynomials() {
        // (x − 1)(x + 2)(x − 3) = x³ − 2x² − 5x + 6; x³ − 1 (one real root).
        assert!((largest_cubic_root(-2.0, -5.0, 6.0) - 3.0).abs() < 1e-12);
        assert!((largest_cubic_root(0.0, 0.0, -1.0) - 1.0).abs() < 1e-12);
        // (v − 1)(v − 2)(v + 3)(v − 0.5)
        let mut q = [(0.0, false); 4];
        let n = quartic_roots_in(&[1.0, -0.5, -7.0, 9.5, -3.0], -10.0, 10.0, &mut q);
        assert_eq!(n, 4, "{q:?}");
        for (a, b) in q[..n].iter().zip([2.0, 1.0, 0.5, -3.0]) {
            assert!((a.0 - b).abs() < 1e-12 && !a.1, "{q:?}");
        }
        // Only the roots inside the interval.
        let n = quartic_roots_in(&[1.0, -0.5, -7.0, 9.5, -3.0], 0.0, 1.5, &mut q);
        assert_eq!(n, 2);
        assert!(
            (q[0].0 - 1.0).abs() < 1e-12 && (q[1].0 - 0.5).abs() < 1e-12,
            "{q:?}"
        );
        // A double root, (x − 1)²(x + 2)(x − 3), and the same lifted off zero by a hair
        // (a complex pair: a near miss).
        let n = quartic_roots_in(&[1.0, -3.0, -3.0, 11.0, -6.0], -5.0, 5.0, &mut q);
        assert!(
            q[..n].iter().any(|r| (r.0 - 1.0).abs() < 1e-6),
            "{:?}",
            &q[..n]
        );
        let n = quartic_roots_in(&[1.0, -3.0, -3.0, 11.0, -6.0 - 1e-6], -5.0, 5.0, &mut q);
        assert!(
            q[..n].iter().any(|r| (r.0 - 1.0).abs() < 1e-2 && r.1),
            "{:?}",
            &q[..n]
        );
    }

    #[test]
    fn eq3_as_printed_is_the_same_polynomial_shifted() {
        let poly = |c: &[f64; 5], x: f64| (((c[0] * x + c[1]) * x + c[2]) * x + c[3]) * x + c[4];
        for (t2, x_c, th, rw) in [
            (0.04f64, 1.2f64, 2.0, 0.7),
            (0.3, 0.4, 2.9, 0.68),
            (0.0, 3.0, 3.1, 0.5),
        ] {
            let rho = (1.0 + x_c * x_c).sqrt();
            let (x_b, y_b) = (rho * f64::cos(th), rho * f64::sin(th));
            let paper = paper_eq3(t2, x_c, x_b, y_b, rw);
            let ours = quartic_in_x_m(t2, x_c, x_b, y_b, rw);
            for k in -10..=10 {
                let x_m = k as f64 * 0.1;
                let (a, b) = (poly(&paper, x_m - x_c), poly(&ours, x_m));
                assert!((a - b).abs() < 1e-9 * (1.0 + a.abs()), "{a} {b}");
            }
        }
    }

    #[test]
    fn cube_roots_to_the_last_bits() {
        for k in -300..=300 {
            let x = 1.37f64.powi(k) * if k % 2 == 0 { 1.0 } else { -1.0 };
            let (a, b) = (cbrt(x), x.cbrt());
            assert!(
                (a - b).abs() <= 4.0 * f64::EPSILON * b.abs(),
                "{x}: {a} {b}"
            );
        }
        assert_eq!(cbrt(0.0), 0.0);
        assert_eq!(cbrt(-27.0), -3.0);
    }

    #[test]
    fn a_triangle_that_is_not_isosceles_is_refused() {
        let l = Vector3::new(-0.19, 0.0, 0.0);
        let r = Vector3::new(0.19, 0.0, 0.0);
        assert!(IsoscelesTriangle::new(l, Vector3::new(0.01, 0.13, 0.0), r).is_none());
        assert!(IsoscelesTriangle::new(l, Vector3::zeros(), r).is_none());
        assert!(IsoscelesTriangle::new(l, l, l).is_none());
        assert!(IsoscelesTriangle::new(l, Vector3::new(0.0, 0.13, 0.0), r).is_some());
    }

    #[test]
    fn the_true_pose_is_among_the_solutions_over_a_grid() {
        let tri = triangle();
        let [l, m, r] = *tri.points();
        let mut worst: f64 = 0.0;
        let mut cases = 0;
        for d in [0.5, 1.0, 2.0, 4.0, 7.0, 10.0, 15.0] {
            for tilt in [0.0, 10.0, 25.0, 45.0, 60.0] {
                for yaw in (0..360).step_by(30) {
                    let truth = pose(d, tilt, yaw as f64, Vector2::new(0.05, -0.1));
                    let sols = tri.solve(&truth.apply(&l), &truth.apply(&m), &truth.apply(&r));
                    let e = nearest(&sols, &truth) / d.max(1.0);
                    assert!(
                        e < 1e-8,
                        "d {d} tilt {tilt} yaw {yaw}: {e} ({} sols)",
                        sols.len()
                    );
                    worst = worst.max(e);
                    cases += 1;
                }
            }
        }
        assert_eq!(cases, 7 * 5 * 12);
        assert!(worst < 1e-8, "{worst}");
    }

    proptest! {
        /// Exact on noise-free points anywhere in the operating range (0.5–20 m, up to 70° off
        /// the board's normal, any yaw, the camera rolled any way, the pattern anywhere in a
        /// 90° view), and the same as the general solver's nearest solution.
        #[test]
        fn exact_and_equal_to_the_general_solver(
            d in 0.5f64..20.0, tilt in 0.0f64..70.0, yaw in 0.0f64..360.0,
            ox in -0.5f64..0.5, oy in -0.5f64..0.5,
            aim_x in -0.7f64..0.7, aim_y in -0.7f64..0.7, roll in -3.2f64..3.2,
        ) {
            let tri = triangle();
            let [l, m, r] = *tri.points();
            let base = pose(d, tilt, yaw, Vector2::new(ox, oy));
            // Aim away from the pattern and roll about the optical axis.
            let turn = Rotation3::from_axis_angle(&Vector3::z_axis(), roll)
                * Rotation3::from_euler_angles(aim_y * 0.6, aim_x * 0.6, 0.0);
            let truth = MarkerToCamera {
                rotation: turn * base.rotation,
                translation: turn * base.translation,
            };
            let rays = [l, m, r].map(|p| truth.apply(&p));
            prop_assume!(rays.iter().all(|q| q.z > 0.05 * q.norm()));
            let sols = tri.solve(&rays[0], &rays[1], &rays[2]);
            let scale = d.max(1.0);
            let ours = nearest(&sols, &truth) / scale;
            prop_assert!(ours < 1e-7, "ours {ours}, {} solutions", sols.len());
            // Every exact solution maps the three points onto their rays.
            for (s, near_miss) in sols.iter_with_near_miss() {
                let off = [l, m, r]
                    .iter()
                    .zip(&rays)
                    .map(|(p, q)| (s.apply(p).normalize() - q.normalize()).norm())
                    .fold(0.0, f64::max);
                prop_assert!(near_miss || off < 1e-8, "{off}");
            }
            // The general solver's solution nearest the truth is ours (where it has one: seen
            // straight on, the double root falls between its eigenvalue test's cracks).
            let general = solve_p3p(&[l, m, r], &rays);
            if let Some(g) = general
                .iter()
                .min_by(|a, b| error(a, &truth).total_cmp(&error(b, &truth)))
            {
                // Where its double root is only approximate it is farther from the truth than
                // ours; elsewhere the two agree.
                let theirs = error(g, &truth) / scale;
                let same = sols.iter().map(|s| error(s, g)).fold(f64::INFINITY, f64::min) / scale;
                prop_assert!(same < 1e-6 || ours <= theirs, "{same} {ours} {theirs}");
            }
        }
    }
}
