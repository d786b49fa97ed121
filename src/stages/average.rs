//! Stage 2, the Averaging Unit (AU, paper §9.2): combines the eight MUs' local sums into
//! the two measured points (eqn 7, over the valid triples only — docs/equations.md §2), their spread,
//! and moves them into the robot base frame (eqn 6 corrected: P_R = P_E − origin).
//!
//! Beyond the paper, [`refine`] takes the eqn-7 points as the start of a
//! Gauss–Newton fit over all valid ranges of the array (`lsq`), and the `robust` solver then
//! rejects the receiver whose leave-one-out studentised residual shows an echo, keeping at
//! least [`MIN_RECEIVERS`], and fits again. With the speed of sound fitted, both arrays are
//! one problem: 16 ranges, 7 unknowns (Q, P1 and the speed).

use nalgebra::{SMatrix, SVector, Vector3};

use crate::rig::{Geometry, RECEIVERS, Solver};
use crate::sensor::Ranges;
use crate::stages::measure::{CornerMeasurement, Native, Pair, PointSums};

/// A measured point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    /// Environment frame, metres.
    pub env_m: Vector3<f64>,
    /// Robot base frame, metres.
    pub base_m: Vector3<f64>,
    /// RMS distance of the triple estimates from their mean, metres.
    pub spread_m: f64,
}

/// A set of receivers (0-based indices), a bit each.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReceiverSet(pub u8);

impl ReceiverSet {
    pub fn insert(&mut self, k: usize) {
        self.0 |= 1 << k;
    }
    pub fn contains(self, k: usize) -> bool {
        self.0 & (1 << k) != 0
    }
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// The receivers in increasing order.
    pub fn iter(self) -> impl Iterator<Item = usize> {
        (0..RECEIVERS).filter(move |&k| self.contains(k))
    }
}

/// One array's result: how many triples it used and, if any, the point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArrayFix {
    pub triples: u8,
    pub rejected: u8,
    pub fix: Option<Fix>,
    /// Receivers whose range the robust AU rejected as an echo (0-based); empty for the
    /// other solvers.
    pub rejected_receivers: ReceiverSet,
    /// RMS range residual of the final point over the ranges it kept, metres (for the
    /// paper's solver, of the eqn-7 point over all valid ranges).
    pub residual_m: Option<f64>,
    /// The residuals are more than the rig's stated count noise allows (χ² at 99.9%).
    pub residual_excess: bool,
}

impl ArrayFix {
    /// The (first) receiver the robust AU rejected, 0-based: what the tracker may read.
    pub fn rejected_receiver(&self) -> Option<usize> {
        self.rejected_receivers.iter().next()
    }
}

/// What the AU passes on: Q (wrist array) and P1 (tool array).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Averaged {
    pub wrist: ArrayFix,
    pub tool: ArrayFix,
    /// The speed of sound fitted to the ranges, m/s (only with the speed fitted).
    pub fitted_speed_mps: Option<f64>,
}

fn combine(geometry: &Geometry, base_origin_m: &Vector3<f64>, parts: impl Iterator<Item = PointSums>) -> ArrayFix {
    let (mut sum, mut sum_sq, mut n, mut rejected) = (Vector3::zeros(), 0.0, 0u8, 0u8);
    for p in parts {
        sum += p.sum_m;
        sum_sq += p.sum_sq_m2;
        n += p.used;
        rejected += p.rejected;
    }
    let fix = (n > 0).then(|| {
        // Eqn 7 corrected: divide by the number of valid triples, weighting each corner by
        // its count (the corners send sums, not means).
        let env_m = sum / f64::from(n);
        let centred = env_m - geometry.centroid_m;
        let var = (sum_sq / f64::from(n) - centred.norm_squared()).max(0.0);
        Fix {
            env_m,
            base_m: env_m - base_origin_m,
            spread_m: var.sqrt(),
        }
    });
    ArrayFix {
        triples: n,
        rejected,
        fix,
        rejected_receivers: ReceiverSet::default(),
        residual_m: None,
        residual_excess: false,
    }
}

/// The paper's AU (eqn 7).
pub fn average(
    geometry: &Geometry,
    base_origin_m: &Vector3<f64>,
    corners: &[CornerMeasurement; RECEIVERS],
) -> Averaged {
    let mut out = Averaged::default();
    average_into(geometry, base_origin_m, corners, &mut out);
    out
}

/// [`average`] into `out`.
pub fn average_into(
    geometry: &Geometry,
    base_origin_m: &Vector3<f64>,
    corners: &[CornerMeasurement; RECEIVERS],
    out: &mut Averaged,
) {
    out.wrist = combine(geometry, base_origin_m, corners.iter().map(|c| c.wrist));
    out.tool = combine(geometry, base_origin_m, corners.iter().map(|c| c.tool));
    out.fitted_speed_mps = None;
}

/// What the AU's refinement needs beyond the MUs' sums.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refinement {
    pub solver: Solver,
    /// Standard deviation of one range, metres (count noise and rounding).
    pub range_sigma_m: f64,
    /// Fit the speed of sound too (a scale common to all 16 ranges).
    pub fit_speed: bool,
    /// The speed of sound the ranges were computed with, m/s.
    pub speed_mps: f64,
}

/// The fewest receivers an array keeps: three ranges fix a point, a fourth checks it.
pub const MIN_RECEIVERS: usize = 4;

/// A range is rejected when its leave-one-out studentised residual exceeds the Student-t
/// quantile for the degrees of freedom left without it, at a two-sided 1e-4 per range
/// (about 1e-3 per array of eight: a Bonferroni bound on false rejections even when the
/// rig understates its noise). Index: degrees of freedom, 1…4 (eight receivers, three
/// coordinates, one range left out); from the 0.99995 column of a t table. The scale is
/// the spread of the array's other residuals, never below the stated noise, so at the
/// stated noise a good range would have to be a 13 σ draw; an echo 1% long at 1.5 m is
/// some 40 σ. With five receivers (one degree of freedom) no range can be singled out.
pub const REJECT_T_QUANTILE: [f64; 5] = [f64::INFINITY, 6366.2, 70.70, 22.20, 13.03];

/// The share of the rejection bound below which [`worst`] passes a range without the full
/// test: far enough below 1 that no rounding crosses it.
const SCREEN_SHARE: f64 = 0.99;

fn reject_threshold(dof: usize) -> f64 {
    REJECT_T_QUANTILE.get(dof).copied().unwrap_or(REJECT_T_QUANTILE[4])
}

/// Standard normal quantile of the residual test: 99.9%, one-sided.
const RESIDUAL_TEST_Z: f64 = 3.090;

/// Gauss–Newton stops when its step moves no parameter more than this: 0.1 µm, three
/// thousand times below a count's 0.3 mm (the speed ratio is dimensionless; 1e-7 of it is
/// 0.03 mm/s, 1e-4 °C).
const STEP_TOLERANCE: f64 = 1e-7;
const MAX_ITERATIONS: usize = 30;

/// The fitted speed must stay within this factor of the nominal one: beyond it the fit has
/// found something other than the air (a degenerate geometry), and is not used.
const MAX_SPEED_RATIO: f64 = 1.25;

/// Upper 99.9% point of χ² with `dof` degrees of freedom (Wilson–Hilferty: within 4% of
/// the exact quantile from 1 degree of freedom up, and above it, so the test errs towards
/// not flagging).
fn chi2_999(dof: f64) -> f64 {
    let a = 2.0 / (9.0 * dof);
    dof * (1.0 - a + RESIDUAL_TEST_Z * a.sqrt()).powi(3)
}

type Params = SVector<f64, 7>;

/// Observations: index `array · 8 + receiver`; `range` where valid and kept.
type Obs = [Option<f64>; 2 * RECEIVERS];

/// A converged least-squares fit of ranges (paper eqn 1 inverted: |P − R_k| = k · l_k).
#[derive(Debug, Clone)]
struct Fitted {
    /// Q (0..3) and P1 (3..6) in the environment frame, and the speed ratio (6).
    x: Params,
    residual: [f64; 2 * RECEIVERS],
    leverage: [f64; 2 * RECEIVERS],
}

/// The model's residual and Jacobian row for observation `i` at `x`.
fn row(
    positions: &[Vector3<f64>; RECEIVERS],
    x: &Params,
    i: usize,
    range_m: f64,
    fit_speed: bool,
) -> Option<(f64, Params)> {
    let (a, k) = (i / RECEIVERS, i % RECEIVERS);
    let p = Vector3::new(x[3 * a], x[3 * a + 1], x[3 * a + 2]);
    let d = p - positions[k];
    let dist = d.norm();
    // On a receiver the direction is undefined: no fit.
    if dist.is_nan() || dist <= 1e-9 {
        return None;
    }
    let mut j = Params::zeros();
    for c in 0..3 {
        j[3 * a + c] = d[c] / dist;
    }
    let scale = if fit_speed { x[6] } else { 1.0 };
    if fit_speed {
        j[6] = -range_m;
    }
    Some((dist - scale * range_m, j))
}

/// Gauss–Newton from `x0` over the observations `obs`, into `fit`; `active[a]`: array `a`
/// is fitted. `None` on singular normal equations, a point on a receiver, or no
/// convergence. In place: a fit is 312 bytes, and returned by value it was copied twice.
fn gauss_newton(
    positions: &[Vector3<f64>; RECEIVERS],
    obs: &Obs,
    active: [bool; 2],
    fit_speed: bool,
    x0: Params,
    fit: &mut Option<Fitted>,
) {
    let params = 3 * active.iter().filter(|&&a| a).count() + usize::from(fit_speed);
    if obs.iter().filter(|o| o.is_some()).count() < params {
        *fit = None;
        return;
    }
    // Field by field: a whole new Fitted would be built aside and copied in.
    let f = fit.get_or_insert_with(|| Fitted {
        x: x0,
        residual: [0.0; 2 * RECEIVERS],
        leverage: [0.0; 2 * RECEIVERS],
    });
    f.x = x0;
    f.residual.fill(0.0);
    f.leverage.fill(0.0);
    // One array at the nominal speed: three unknowns, a 3 × 3 system (the common case; a
    // quarter of the work of the general one).
    let solved = if !fit_speed && active[0] != active[1] {
        let a = usize::from(active[1]);
        let p0 = [x0[3 * a], x0[3 * a + 1], x0[3 * a + 2]];
        point_least_squares::<Native>(positions, obs, a, p0, &mut f.residual, &mut f.leverage)
            .map(|p| f.x.fixed_rows_mut::<3>(3 * a).copy_from_slice(&p))
    } else {
        // Parameters not in the problem: a unit diagonal, a zero step.
        let pad = Params::from_fn(|c, _| {
            let inactive = if c < 6 { !active[c / 3] } else { !fit_speed };
            if inactive { 1.0 } else { 0.0 }
        });
        let row = |x: &Params, i, r| row(positions, x, i, r, fit_speed);
        least_squares(obs, x0, row, pad, &mut f.residual, &mut f.leverage).map(|x| f.x = x)
    };
    if solved.is_none() {
        *fit = None;
    }
}

/// A symmetric 3 × 3 matrix by rows; only the lower triangle is kept up to date.
type Sym3 = [[f64; 3]; 3];

/// The lower Cholesky factor of a symmetric positive-definite 3 × 3 matrix (its lower
/// triangle read), `None` otherwise. The operations, and their order, are those of
/// nalgebra's `Cholesky::new`, so that the fit is the general path's to the bit.
#[inline(always)]
fn cholesky3(m: &Sym3) -> Option<Sym3> {
    // nalgebra's test: not zero and a square root (so neither negative nor NaN).
    let root = |v: f64| (v > 0.0).then(|| v.sqrt());
    let mut l = *m;
    let d0 = root(l[0][0])?;
    l[0][0] = d0;
    l[1][0] /= d0;
    l[2][0] /= d0;
    let f = -l[1][0];
    l[1][1] += f * l[1][0];
    l[2][1] += f * l[2][0];
    let d1 = root(l[1][1])?;
    l[1][1] = d1;
    l[2][1] /= d1;
    let f = -l[2][0];
    l[2][2] += f * l[2][0];
    let f = -l[2][1];
    l[2][2] += f * l[2][1];
    l[2][2] = root(l[2][2])?;
    Some(l)
}

/// Solves L·Lᵀ·x = b for the factor of [`cholesky3`], in nalgebra's order of operations
/// (forward substitution by columns, back substitution by dot products from zero).
#[inline(always)]
fn cholesky3_solve(l: &Sym3, b: [f64; 3]) -> [f64; 3] {
    let mut b = b;
    let c = b[0] / l[0][0];
    b[0] = c;
    b[1] += -c * l[1][0];
    b[2] += -c * l[2][0];
    let c = b[1] / l[1][1];
    b[1] = c;
    b[2] += -c * l[2][1];
    b[2] /= l[2][2];
    b[2] = (b[2] - 0.0) / l[2][2];
    b[1] = (b[1] - (0.0 + l[2][1] * b[2])) / l[1][1];
    b[0] = (b[0] - (0.0 + l[1][0] * b[1] + l[2][0] * b[2])) / l[0][0];
    b
}

/// The receivers' positions two by two: `[pair][coordinate]`, lanes receivers 2·pair and
/// 2·pair + 1.
type ReceiverLanes<P> = [[P; 3]; RECEIVERS / 2];

fn receiver_lanes<P: Pair>(positions: &[Vector3<f64>; RECEIVERS]) -> ReceiverLanes<P> {
    std::array::from_fn(|k| {
        let (r0, r1) = (&positions[2 * k], &positions[2 * k + 1]);
        [P::new([r0.x, r1.x]), P::new([r0.y, r1.y]), P::new([r0.z, r1.z])]
    })
}

/// Receivers `k` and `k + 1` seen from `p`: the distances and the directions (the Jacobian
/// rows of |p − R_k|), each lane the three-unknown model's arithmetic, as nalgebra's norm
/// orders it.
#[inline(always)]
fn directions<P: Pair>(receivers: &[P; 3], p: &[P; 3]) -> (P, [P; 3]) {
    let d = [p[0].sub(receivers[0]), p[1].sub(receivers[1]), p[2].sub(receivers[2])];
    let dist = P::splat(0.0)
        .add(d[0].mul(d[0]).add(d[1].mul(d[1])).add(d[2].mul(d[2])))
        .sqrt();
    (dist, [d[0].div(dist), d[1].div(dist), d[2].div(dist)])
}

/// Bits `k` and `k + 1` of `valid` where the distance `dist` gives no Jacobian row: within
/// 1e-9 of the receiver (its direction undefined) or NaN.
#[inline(always)]
fn on_receivers<P: Pair>(dist: P, valid: u8, k: usize) -> u8 {
    !(P::bits(dist.gt(P::splat(1e-9))) << k) & valid & 0b11 << k
}

/// The normal matrix JᵀJ (lower triangle), the gradient JᵀE and the cost EᵀE of the
/// three-unknown model at `p` over the receivers set in `valid` (ranges `range_m`); `None`
/// where `p` is on one of them. Two receivers side by side, and each added in turn in
/// receiver order as the general path adds its rows: products of a receiver's
/// (j₀, j₁, j₂, e) paired so that each pair's lanes go to two different sums, with a
/// skipped receiver's products +0.0 (an added +0.0 leaves every sum as it was: a sum
/// started at +0.0 is never −0.0).
#[inline(always)]
fn normal_equations<P: Pair>(
    receivers: &ReceiverLanes<P>,
    p: &[f64; 3],
    range_m: &[f64; RECEIVERS],
    valid: u8,
) -> Option<(Sym3, [f64; 3], f64)> {
    let p = p.map(P::splat);
    // Lanes: [JᵀJ₀₀, JᵀJ₁₀], [JᵀJ₂₀, JᵀE₀], [JᵀJ₂₁, JᵀE₁], [JᵀJ₂₂, JᵀE₂], [JᵀJ₁₁, EᵀE].
    let mut sums = [P::splat(0.0); 5];
    let mut on_receiver = 0;
    for (pair, r) in receivers.iter().enumerate() {
        let k = 2 * pair;
        let (dist, j) = directions(r, &p);
        // Tested once at the end: a branch a pair kept every pair's values alive.
        on_receiver |= on_receivers(dist, valid, k);
        let heard = P::mask_of(valid >> k);
        let e = dist.sub(P::new([range_m[k], range_m[k + 1]])).keep(heard);
        let j = j.map(|j| j.keep(heard));
        // Receiver by receiver: (j₀, j₁) and (j₂, e).
        let j01 = [j[0].unpack_lo(j[1]), j[0].unpack_hi(j[1])];
        let j2e = [j[2].unpack_lo(e), j[2].unpack_hi(e)];
        for (a, b) in j01.into_iter().zip(j2e) {
            let c = a.unpack_hi(b);
            sums[0] = sums[0].add(a.mul(a.unpack_lo(a)));
            sums[1] = sums[1].add(b.mul(a.unpack_lo(a)));
            sums[2] = sums[2].add(b.mul(a.unpack_hi(a)));
            sums[3] = sums[3].add(b.mul(b.unpack_lo(b)));
            sums[4] = sums[4].add(c.mul(c));
        }
    }
    if on_receiver != 0 {
        return None;
    }
    let [[j00, j10], [j20, g0], [j21, g1], [j22, g2], [j11, cost]] = sums.map(P::lanes);
    Some(([[j00, 0.0, 0.0], [j10, j11, 0.0], [j20, j21, j22]], [g0, g1, g2], cost))
}

/// Gauss–Newton for one point from `p0` over array `a`'s observations in `obs`: the
/// three-unknown case of [`least_squares`], the same iteration ([`damped_gauss_newton`])
/// and the same arithmetic, on plain arrays (lower triangle only, no pass through generic
/// matrices), two receivers side by side. The residuals and leverages go into array `a`'s
/// slots of `residual` and `leverage`.
fn point_least_squares<P: Pair>(
    positions: &[Vector3<f64>; RECEIVERS],
    obs: &Obs,
    a: usize,
    p0: [f64; 3],
    residual: &mut [f64; 2 * RECEIVERS],
    leverage: &mut [f64; 2 * RECEIVERS],
) -> Option<[f64; 3]> {
    let own = &obs[a * RECEIVERS..(a + 1) * RECEIVERS];
    let range_m: [f64; RECEIVERS] = std::array::from_fn(|k| own[k].unwrap_or(0.0));
    let valid = own
        .iter()
        .enumerate()
        .fold(0u8, |m, (k, o)| m | u8::from(o.is_some()) << k);
    let receivers = receiver_lanes::<P>(positions);
    // nalgebra's amax: |·| folded with `if m >= v { m } else { v }` (NaN-propagating as it is).
    let amax = |v: &[f64; 3]| {
        v[1..]
            .iter()
            .fold(v[0].abs(), |m, s| if m >= s.abs() { m } else { s.abs() })
    };
    let (x, l) = damped_gauss_newton(
        p0,
        |x| normal_equations(&receivers, x, &range_m, valid),
        |jtj, jte| {
            let l = cholesky3(jtj)?;
            let s = cholesky3_solve(&l, *jte);
            Some((l, [-s[0], -s[1], -s[2]]))
        },
        amax,
        |x, step, t| [x[0] + step[0] * t, x[1] + step[1] * t, x[2] + step[2] * t],
    )?;
    // The leverages from the last normal matrix (at most STEP_TOLERANCE from x).
    let (mut e, mut h) = ([0.0; RECEIVERS], [0.0; RECEIVERS]);
    if leverages(&receivers, &x, &range_m, valid, &l, &mut e, &mut h) != 0 {
        return None;
    }
    for k in (0..RECEIVERS).filter(|&k| valid & 1 << k != 0) {
        residual[a * RECEIVERS + k] = e[k];
        leverage[a * RECEIVERS + k] = h[k];
    }
    Some(x)
}

/// The residuals `e` and leverages `h` (J_k (LLᵀ)⁻¹ J_kᵀ) of all eight receivers at `p`
/// (ranges `range_m`), for the factor `l` of the normal matrix, two receivers side by side:
/// lane by lane [`normal_equations`]'s and [`cholesky3_solve`]'s arithmetic in their order,
/// so each is theirs to the bit (`−c·l` added is `c·l` subtracted, exactly). Returns the
/// receivers of `valid` on which `p` lies (see [`on_receivers`]).
#[inline(always)]
fn leverages<P: Pair>(
    receivers: &ReceiverLanes<P>,
    p: &[f64; 3],
    range_m: &[f64; RECEIVERS],
    valid: u8,
    l: &Sym3,
    e: &mut [f64; RECEIVERS],
    h: &mut [f64; RECEIVERS],
) -> u8 {
    let zero = P::splat(0.0);
    let p = p.map(P::splat);
    let [l00, l10, l11, l20, l21, l22] = [l[0][0], l[1][0], l[1][1], l[2][0], l[2][1], l[2][2]].map(P::splat);
    let mut on_receiver = 0;
    for (pair, r) in receivers.iter().enumerate() {
        let k = 2 * pair;
        let (dist, j) = directions(r, &p);
        on_receiver |= on_receivers(dist, valid, k);
        let c0 = j[0].div(l00);
        let c1 = j[1].sub(c0.mul(l10)).div(l11);
        let b2 = j[2].sub(c0.mul(l20)).sub(c1.mul(l21)).div(l22);
        let s2 = b2.sub(zero).div(l22);
        let s1 = c1.sub(zero.add(l21.mul(s2))).div(l11);
        let s0 = c0.sub(zero.add(l10.mul(s1)).add(l20.mul(s2))).div(l00);
        [e[k], e[k + 1]] = dist.sub(P::new([range_m[k], range_m[k + 1]])).lanes();
        [h[k], h[k + 1]] = j[0].mul(s0).add(j[1].mul(s1)).add(j[2].mul(s2)).lanes();
    }
    on_receiver
}

/// Damped Gauss–Newton from `x0`, the iteration of both solvers: `eval(x)` gives the normal
/// matrix JᵀJ, the gradient JᵀE and the cost EᵀE at x (`None`: no fit there), `factor(m, g)`
/// the factor of the normal matrix and the step −m⁻¹g (`None`: singular), `amax` a step's
/// largest magnitude and `advance(x, step, t)` x + t · step. Returns the solution and the
/// factor of the last normal matrix (the one at most [`STEP_TOLERANCE`] from it), `None`
/// without convergence or with a non-finite solution.
fn damped_gauss_newton<X: Copy, M, L>(
    x0: X,
    eval: impl Fn(&X) -> Option<(M, X, f64)>,
    factor: impl Fn(&M, &X) -> Option<(L, X)>,
    amax: impl Fn(&X) -> f64,
    advance: impl Fn(&X, &X, f64) -> X,
) -> Option<(X, L)>
where
    for<'x> &'x X: IntoIterator<Item = &'x f64>,
{
    let mut x = x0;
    let (mut jtj, mut jte, mut current) = eval(&x)?;
    for _ in 0..MAX_ITERATIONS {
        let (l, step) = factor(&jtj, &jte)?;
        // Far below a count (0.3 mm): the last step is taken without a line search (t = 1
        // scales it exactly).
        if amax(&step) < STEP_TOLERANCE {
            x = advance(&x, &step, 1.0);
            return (&x).into_iter().all(|v| v.is_finite()).then_some((x, l));
        }
        // Halve a step that does not lower the cost (far from the minimum).
        let mut t = 1.0;
        let mut accepted = false;
        for _ in 0..20 {
            let trial = advance(&x, &step, t);
            if let Some((j2, e2, c2)) = eval(&trial)
                && c2 <= current
            {
                (x, jtj, jte, current) = (trial, j2, e2, c2);
                accepted = true;
                break;
            }
            t *= 0.5;
        }
        if !accepted {
            // No step lowers the cost: x is the minimum to rounding (and jtj unchanged,
            // so `l` is its factor).
            return (&x).into_iter().all(|v| v.is_finite()).then_some((x, l));
        }
    }
    None
}

/// Damped Gauss–Newton for `N` unknowns: `row(x, i, range)` gives observation `i`'s
/// residual and Jacobian row; `pad` is added to the normal matrix's diagonal. Returns the
/// solution, and leaves the residuals and the leverages h_ii = J_i (JᵀJ)⁻¹ J_iᵀ there in
/// the observed slots of `residual` and `leverage`.
fn least_squares<const N: usize>(
    obs: &Obs,
    x0: SVector<f64, N>,
    row: impl Fn(&SVector<f64, N>, usize, f64) -> Option<(f64, SVector<f64, N>)>,
    pad: SVector<f64, N>,
    residual: &mut [f64; 2 * RECEIVERS],
    leverage: &mut [f64; 2 * RECEIVERS],
) -> Option<SVector<f64, N>> {
    // The normal equations and the cost at x, in one pass over the ranges.
    let eval = |x: &SVector<f64, N>| -> Option<(SMatrix<f64, N, N>, SVector<f64, N>, f64)> {
        let mut jtj = SMatrix::<f64, N, N>::from_diagonal(&pad);
        let mut jte = SVector::<f64, N>::zeros();
        let mut cost = 0.0;
        for (i, o) in obs.iter().enumerate() {
            if let Some(r) = o {
                let (e, j) = row(x, i, *r)?;
                jtj += j * j.transpose();
                jte += j * e;
                cost += e * e;
            }
        }
        Some((jtj, jte, cost))
    };
    let (x, chol) = damped_gauss_newton(
        x0,
        eval,
        |jtj, jte| {
            let chol = jtj.cholesky()?;
            let step = -chol.solve(jte);
            Some((chol, step))
        },
        |step| step.amax(),
        |x, step, t| x + step * t,
    )?;
    // The leverages from the last normal matrix (at most STEP_TOLERANCE from x).
    for (i, o) in obs.iter().enumerate() {
        if let Some(r) = o {
            let (e, j) = row(&x, i, *r)?;
            residual[i] = e;
            leverage[i] = j.dot(&chol.solve(&j));
        }
    }
    Some(x)
}

/// The observation whose linearised leave-one-out studentised residual most exceeds its
/// threshold ([`REJECT_T_QUANTILE`]) among those that may go (their array keeps at least
/// [`MIN_RECEIVERS`] without it). The scale is its own array's: a receiver that echoes for
/// both arrays must not hide behind the other array's echo.
fn worst(fit: &Fitted, obs: &Obs, sigma_m: f64) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for a in 0..2 {
        let range = a * RECEIVERS..(a + 1) * RECEIVERS;
        let n = obs[range.clone()].iter().filter(|o| o.is_some()).count();
        if n <= MIN_RECEIVERS {
            continue;
        }
        // Three coordinates per array, one range left out.
        let dof = n - 4;
        let threshold = reject_threshold(dof);
        // The variance below is never under σ², so a range with e² < threshold² σ² (1 − h)
        // cannot exceed the threshold: screened with SCREEN_SHARE to spare (the rounding of
        // either side is some 1e-15), most rows test no range fully and need no rss.
        let screen_m2 = SCREEN_SHARE * threshold * threshold * sigma_m * sigma_m;
        let mut rss = None;
        for i in range.clone().filter(|&i| obs[i].is_some()) {
            let one_minus_h = 1.0 - fit.leverage[i];
            // A range the fit passes through exactly (leverage 1) cannot be tested.
            if one_minus_h.is_nan() || one_minus_h <= 1e-6 {
                continue;
            }
            let e = fit.residual[i];
            if e * e < screen_m2 * one_minus_h {
                continue;
            }
            let rss = *rss.get_or_insert_with(|| {
                range
                    .clone()
                    .filter(|&j| obs[j].is_some())
                    .map(|j| fit.residual[j].powi(2))
                    .sum::<f64>()
            });
            // The variance without observation i (the deletion formula), floored at the
            // stated noise so that a row of tiny residuals does not make noise look like
            // an echo.
            let s2 = ((rss - e * e / one_minus_h) / dof as f64).max(sigma_m * sigma_m);
            let excess = e.abs() / (s2 * one_minus_h).sqrt() / threshold;
            if excess > 1.0 && best.is_none_or(|(_, b)| excess > b) {
                best = Some((i, excess));
            }
        }
    }
    best.map(|(i, _)| i)
}

/// How many stated σ a range's leave-one-out prediction must miss by in the exact test:
/// as far as the linearised test asks at eight receivers.
pub const REJECT_SIGMAS: f64 = 13.03;

/// In the exact test, the share of an array's squared residual that may remain once the
/// range is left out: at most a quarter, i.e. the range carried most of it.
const EXPLAINED_SHARE: f64 = 0.25;

/// The exact leave-one-out test of array `a`, for an array that fails the residual test
/// although no linearised residual stands out: a large echo can bend the fit so far that
/// the residuals no longer point at it, and a second echo inflates the spread the first
/// is measured against. Each range is left out in turn, the fit repeated and the range
/// predicted; the one whose prediction misses most goes if it misses by more than
/// [`REJECT_SIGMAS`] of the stated noise (the scale here is the stated noise, not the
/// residuals' spread, which the other echo inflates).
fn leave_each_out(
    positions: &[Vector3<f64>; RECEIVERS],
    fit: &Fitted,
    obs: &Obs,
    a: usize,
    active: [bool; 2],
    fit_speed: bool,
    sigma_m: f64,
) -> Option<usize> {
    let range = a * RECEIVERS..(a + 1) * RECEIVERS;
    let n = obs[range.clone()].iter().filter(|o| o.is_some()).count();
    if n <= MIN_RECEIVERS {
        return None;
    }
    let rss: f64 = range
        .clone()
        .filter(|&j| obs[j].is_some())
        .map(|j| fit.residual[j].powi(2))
        .sum();
    let mut best: Option<(usize, f64)> = None;
    let mut refit = None;
    for i in range.clone().filter(|&i| obs[i].is_some()) {
        let mut without = *obs;
        without[i] = None;
        gauss_newton(positions, &without, active, fit_speed, fit.x, &mut refit);
        let Some(f) = &refit else {
            continue;
        };
        let Some((miss, _)) = row(positions, &f.x, i, obs[i].unwrap_or_default(), fit_speed) else {
            continue;
        };
        // The range must explain the inconsistency: a scale error common to all ranges
        // (a wrong temperature) is not an echo, and no single range carries it.
        let rss_without: f64 = range
            .clone()
            .filter(|&j| without[j].is_some())
            .map(|j| f.residual[j].powi(2))
            .sum();
        if rss_without > EXPLAINED_SHARE * rss {
            continue;
        }
        let excess = miss.abs() / sigma_m / REJECT_SIGMAS;
        if excess > 1.0 && best.is_none_or(|(_, b)| excess > b) {
            best = Some((i, excess));
        }
    }
    best.map(|(i, _)| i)
}

/// RMS residual and the χ² test of array `a` of a fit.
fn array_residual(fit: &Fitted, obs: &Obs, a: usize, sigma_m: f64) -> (f64, bool) {
    let (mut rss, mut n) = (0.0, 0usize);
    for k in 0..RECEIVERS {
        if obs[a * RECEIVERS + k].is_some() {
            rss += fit.residual[a * RECEIVERS + k].powi(2);
            n += 1;
        }
    }
    let rms = if n > 0 { (rss / n as f64).sqrt() } else { 0.0 };
    let excess = n > 3 && rss > sigma_m * sigma_m * chi2_999((n - 3) as f64);
    (rms, excess)
}

/// RMS range residual of a point over an array's valid ranges (the paper's solver's
/// diagnostic), with the χ² test.
fn point_residual(
    positions: &[Vector3<f64>; RECEIVERS],
    p_env_m: &Vector3<f64>,
    ranges: &Ranges,
    sigma_m: f64,
) -> (f64, bool) {
    let (mut rss, mut n) = (0.0, 0usize);
    for (k, r) in ranges.0.iter().enumerate() {
        if let Some(r) = r {
            rss += ((p_env_m - positions[k]).norm() - r).powi(2);
            n += 1;
        }
    }
    let rms = if n > 0 { (rss / n as f64).sqrt() } else { 0.0 };
    (rms, n > 3 && rss > sigma_m * sigma_m * chi2_999((n - 3) as f64))
}

/// The AU beyond eqn 7: `paper` only adds the residual of the eqn-7 points;
/// `lsq` refines them by Gauss–Newton over all valid ranges; `robust` also rejects echoes.
/// Where a fit cannot be made (singular normal equations, no convergence, a speed outside
/// 1/1.25…1.25 of the nominal), the eqn-7 points stand. In place: `out` holds the eqn-7
/// points on entry.
pub fn refine(
    geometry: &Geometry,
    base_origin_m: &Vector3<f64>,
    out: &mut Averaged,
    wrist_ranges: &Ranges,
    tool_ranges: &Ranges,
    settings: &Refinement,
) {
    let positions = &geometry.positions_m;
    let sigma_m = settings.range_sigma_m;
    let ranges = [wrist_ranges, tool_ranges];
    // The paper's points, with their residual as a diagnostic, for the arrays not `fitted`
    // (a fit's own residual replaces it: computed first, it was thrown away).
    let diagnose = |out: &mut Averaged, fitted: [bool; 2]| {
        for (a, arr) in [&mut out.wrist, &mut out.tool].into_iter().enumerate() {
            if let Some(f) = arr.fix.filter(|_| !fitted[a]) {
                (arr.residual_m, arr.residual_excess) = {
                    let (rms, excess) = point_residual(positions, &f.env_m, ranges[a], sigma_m);
                    (Some(rms), excess)
                };
            }
        }
    };
    if settings.solver == Solver::Paper {
        diagnose(out, [false; 2]);
        return;
    }
    let start = [out.wrist.fix, out.tool.fix];
    // An array takes part with a start (eqn 7) and at least three ranges.
    let valid = |a: usize| ranges[a].0.iter().filter(|r| r.is_some()).count();
    // Written out: the array map was an out-of-line call.
    let active = [start[0].is_some() && valid(0) >= 3, start[1].is_some() && valid(1) >= 3];
    if !active[0] && !active[1] {
        diagnose(out, [false; 2]);
        return;
    }
    let mut obs: Obs = [None; 2 * RECEIVERS];
    for a in 0..2 {
        if active[a] {
            for k in 0..RECEIVERS {
                obs[a * RECEIVERS + k] = ranges[a].0[k];
            }
        }
    }
    let mut x0 = Params::zeros();
    for (a, f) in start.iter().enumerate() {
        if let Some(f) = f {
            x0.fixed_rows_mut::<3>(3 * a).copy_from(&f.env_m);
        }
    }
    x0[6] = 1.0;
    // Rejection from `obs` on, with or without the speed as an unknown, into `fit` (`None`
    // where no fit is made) and the active arrays' `stats` (RMS residual and χ² test);
    // what is rejected is taken out of `obs` and added to `rejected`. All in place: the
    // fit, the ranges and the sets are some 600 bytes, and passed in and out by value they
    // were copied each time.
    let fit_all = |active: [bool; 2],
                   fit_speed: bool,
                   obs: &mut Obs,
                   rejected: &mut [ReceiverSet; 2],
                   mut x: Params,
                   fit: &mut Option<Fitted>,
                   stats: &mut [(f64, bool); 2]| {
        loop {
            gauss_newton(positions, obs, active, fit_speed, x, fit);
            let Some(f) = fit.as_ref() else {
                return;
            };
            if fit_speed && !(1.0 / MAX_SPEED_RATIO..=MAX_SPEED_RATIO).contains(&f.x[6]) {
                *fit = None;
                return;
            }
            let residual_test = |stats: &mut [(f64, bool); 2]| {
                for a in (0..2).filter(|&a| active[a]) {
                    stats[a] = array_residual(f, obs, a, sigma_m);
                }
            };
            if settings.solver != Solver::Robust {
                residual_test(stats);
                return;
            }
            let reject = match worst(f, obs, sigma_m) {
                Some(i) => Some(i),
                // A large echo can bend the fit so far that the linearised residuals no
                // longer point at it: an array that fails the residual test is tested
                // exactly.
                None => {
                    residual_test(stats);
                    (0..2)
                        .filter(|&a| active[a] && stats[a].1)
                        .find_map(|a| leave_each_out(positions, f, obs, a, active, fit_speed, sigma_m))
                }
            };
            let Some(i) = reject else {
                return;
            };
            obs[i] = None;
            rejected[i / RECEIVERS].insert(i % RECEIVERS);
            // Test again after a rejection, from where this fit ended.
            x = f.x;
        }
    };
    // At the nominal speed the two arrays are separate problems: one that cannot be fitted
    // leaves the other's fit alone.
    let mut x = x0;
    let mut kept: Obs = [None; 2 * RECEIVERS];
    let mut rejected = [ReceiverSet::default(); 2];
    let mut fitted = [false; 2];
    let mut stats = [(0.0, false); 2];
    for a in 0..2 {
        if !active[a] {
            continue;
        }
        let only = [a == 0, a == 1];
        let mut own: Obs = [None; 2 * RECEIVERS];
        own[a * RECEIVERS..(a + 1) * RECEIVERS].copy_from_slice(&obs[a * RECEIVERS..(a + 1) * RECEIVERS]);
        let mut r = rejected;
        let mut fit = None;
        let mut s = stats;
        fit_all(only, false, &mut own, &mut r, x0, &mut fit, &mut s);
        if let Some(fit) = &fit {
            x.fixed_rows_mut::<3>(3 * a).copy_from(&fit.x.fixed_rows::<3>(3 * a));
            kept[a * RECEIVERS..(a + 1) * RECEIVERS].copy_from_slice(&own[a * RECEIVERS..(a + 1) * RECEIVERS]);
            rejected[a] = r[a];
            stats[a] = s[a];
            fitted[a] = true;
        }
    }
    // With the speed fitted, both arrays are one problem, from the echoes found at the
    // nominal speed on (a free scale would absorb part of an echo common to both arrays;
    // the exact test's EXPLAINED_SHARE keeps a wrong temperature from looking like echoes
    // there).
    if settings.fit_speed && fitted.iter().any(|&f| f) {
        // A failed fit leaves what the nominal speed kept and rejected.
        let (mut o, mut r, mut s) = (kept, rejected, stats);
        let mut fit = None;
        fit_all(fitted, true, &mut o, &mut r, x, &mut fit, &mut s);
        if let Some(fit) = &fit {
            out.fitted_speed_mps = Some(fit.x[6] * settings.speed_mps);
            x = fit.x;
            rejected = r;
            stats = s;
        }
    }
    for (a, arr) in [&mut out.wrist, &mut out.tool].into_iter().enumerate() {
        let Some(f) = arr.fix.as_mut().filter(|_| fitted[a]) else {
            continue;
        };
        let env_m = Vector3::new(x[3 * a], x[3 * a + 1], x[3 * a + 2]);
        f.env_m = env_m;
        f.base_m = env_m - base_origin_m;
        (arr.residual_m, arr.residual_excess) = (Some(stats[a].0), stats[a].1);
        arr.rejected_receivers = rejected[a];
    }
    diagnose(out, fitted);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::Rig;
    use crate::stages::measure::{Scalars, Trilateration, measure, trilaterate};

    #[test]
    fn mean_weights_corners_by_their_triple_counts_and_moves_to_the_base_frame() {
        let rig = Rig::default();
        let g = &rig.geometry;
        let p = Vector3::new(1.3, 0.4, 1.6);
        let mut r = Ranges(g.positions_m.map(|x| Some((p - x).norm())));
        // Perturb one range so the triple estimates differ, and block one receiver so the
        // corners carry different counts.
        r.0[2] = r.0[2].map(|d| d + 0.002);
        r.0[5] = None;
        let corners = measure(g, &r, &r, 0.005);
        let a = average(g, &rig.base_origin_m, &corners);
        // Reference: the plain mean over every individual triple estimate.
        let mut all = Vec::new();
        for t in g.all_triples() {
            if let [Some(a), Some(b), Some(c)] = t.receivers.map(|k| r.0[k])
                && let Trilateration::Point(q) = trilaterate(t, [a, b, c], 0.005)
            {
                all.push(q);
            }
        }
        let mean = all.iter().sum::<Vector3<f64>>() / all.len() as f64;
        let rms = (all.iter().map(|q| (q - mean).norm_squared()).sum::<f64>() / all.len() as f64).sqrt();
        let fix = a.wrist.fix.unwrap();
        assert_eq!(usize::from(a.wrist.triples), all.len());
        assert_eq!(a.wrist.triples, 15);
        assert!((fix.env_m - mean).norm() < 1e-12);
        assert!((fix.spread_m - rms).abs() < 1e-9 && rms > 1e-4);
        assert!((fix.base_m - (mean - Vector3::new(1.0, 1.0, 1.0))).norm() < 1e-12);
    }

    /// Exact ranges from `p` (environment frame) to every receiver, then `f` applied.
    fn ranges_from(g: &Geometry, p: Vector3<f64>, f: impl Fn(usize, f64) -> Option<f64>) -> Ranges {
        Ranges(std::array::from_fn(|k| f(k, (p - g.positions_m[k]).norm())))
    }

    fn refined(rig: &Rig, wrist: &Ranges, tool: &Ranges, solver: Solver, fit_speed: bool) -> Averaged {
        let corners = measure(&rig.geometry, wrist, tool, 0.005);
        let eqn7 = average(&rig.geometry, &rig.base_origin_m, &corners);
        let settings = Refinement {
            solver,
            range_sigma_m: rig.sensor.range_sigma_m(343.0),
            fit_speed,
            speed_mps: 343.0,
        };
        let mut out = eqn7;
        refine(&rig.geometry, &rig.base_origin_m, &mut out, wrist, tool, &settings);
        out
    }

    /// Gauss–Newton converges to far below a count (0.3 mm): 1 µm is ample.
    const EXACT_M: f64 = 1e-6;

    #[test]
    fn least_squares_on_exact_ranges_is_exact_and_the_robust_au_rejects_nothing() {
        let rig = Rig::default();
        let (q, p1) = (Vector3::new(1.3, 0.4, 1.6), Vector3::new(1.35, 0.45, 1.55));
        let w = ranges_from(&rig.geometry, q, |_, d| Some(d));
        let t = ranges_from(&rig.geometry, p1, |_, d| Some(d));
        for solver in [Solver::Lsq, Solver::Robust] {
            let a = refined(&rig, &w, &t, solver, false);
            assert!((a.wrist.fix.unwrap().env_m - q).norm() < EXACT_M);
            assert!((a.tool.fix.unwrap().env_m - p1).norm() < EXACT_M);
            assert!(a.wrist.rejected_receivers.is_empty() && a.tool.rejected_receivers.is_empty());
            assert!(a.wrist.residual_m.unwrap() < EXACT_M && !a.wrist.residual_excess);
            assert_eq!(a.fitted_speed_mps, None);
        }
    }

    #[test]
    fn an_echo_is_rejected_by_the_robust_au_and_only_by_it() {
        let rig = Rig::default();
        let q = Vector3::new(0.7, 1.2, 0.9);
        // Receiver 4 (index 3) 3% long, and for the tool array also receiver 7, 1% long:
        // after the first rejection the test runs again.
        let w = ranges_from(&rig.geometry, q, |k, d| Some(if k == 3 { d * 1.03 } else { d }));
        let t = ranges_from(&rig.geometry, q, |k, d| {
            Some(match k {
                3 => d * 1.03,
                6 => d * 1.01,
                _ => d,
            })
        });
        let robust = refined(&rig, &w, &t, Solver::Robust, false);
        assert_eq!(robust.wrist.rejected_receivers.iter().collect::<Vec<_>>(), vec![3]);
        assert_eq!(robust.wrist.rejected_receiver(), Some(3));
        assert_eq!(robust.tool.rejected_receivers.iter().collect::<Vec<_>>(), vec![3, 6]);
        assert!((robust.wrist.fix.unwrap().env_m - q).norm() < EXACT_M);
        assert!((robust.tool.fix.unwrap().env_m - q).norm() < EXACT_M);
        assert!(!robust.wrist.residual_excess);
        let lsq = refined(&rig, &w, &t, Solver::Lsq, false);
        assert!(lsq.wrist.rejected_receivers.is_empty());
        assert!((lsq.wrist.fix.unwrap().env_m - q).norm() > 5e-3);
        assert!(lsq.wrist.residual_excess);
        // The paper's AU keeps eqn 7 and only reports the residual.
        let paper = refined(&rig, &w, &t, Solver::Paper, false);
        let corners = measure(&rig.geometry, &w, &t, 0.005);
        let eqn7 = average(&rig.geometry, &rig.base_origin_m, &corners);
        assert_eq!(paper.wrist.fix, eqn7.wrist.fix);
        assert!(paper.wrist.rejected_receivers.is_empty() && paper.wrist.residual_excess);
    }

    #[test]
    fn at_least_four_receivers_are_kept() {
        let rig = Rig::default();
        let q = Vector3::new(1.1, 0.8, 1.2);
        // Five receivers hear, two of them with echoes: with five no range can be singled
        // out (one degree of freedom), so nothing is rejected and the residual says so.
        let w = ranges_from(&rig.geometry, q, |k, d| match k {
            0..=2 => None,
            3 => Some(d * 1.05),
            _ => Some(d),
        });
        let a = refined(&rig, &w, &w, Solver::Robust, false);
        assert!(a.wrist.rejected_receivers.0.count_ones() as usize <= 5 - MIN_RECEIVERS);
        assert!(a.wrist.fix.is_some());
    }

    #[test]
    fn the_speed_of_sound_is_recovered_from_ranges_at_the_wrong_speed() {
        let rig = Rig::default();
        let (q, p1) = (Vector3::new(1.3, 0.4, 1.6), Vector3::new(1.35, 0.45, 1.55));
        // The true speed is 1% above the nominal 343 m/s: every range reads 1% short.
        let w = ranges_from(&rig.geometry, q, |_, d| Some(d / 1.01));
        let t = ranges_from(&rig.geometry, p1, |_, d| Some(d / 1.01));
        let a = refined(&rig, &w, &t, Solver::Robust, true);
        let c = a.fitted_speed_mps.unwrap();
        assert!((c - 343.0 * 1.01).abs() < 1e-6, "{c}");
        assert!((a.wrist.fix.unwrap().env_m - q).norm() < EXACT_M);
        assert!(a.wrist.rejected_receivers.is_empty());
        // Without the fit the scale error shows in the residual.
        assert!(refined(&rig, &w, &t, Solver::Robust, false).wrist.residual_excess);
    }

    #[test]
    fn degenerate_inputs_give_the_eqn_7_points_or_none_never_nan() {
        let rig = Rig::default();
        let none = Ranges([None; 8]);
        let a = refined(&rig, &none, &none, Solver::Robust, true);
        assert!(a.wrist.fix.is_none() && a.fitted_speed_mps.is_none());
        // Three receivers of one face: exactly determined, nothing to test.
        let q = Vector3::new(1.0, 1.0, 1.0);
        let three = ranges_from(&rig.geometry, q, |k, d| (k < 3).then_some(d));
        let a = refined(&rig, &three, &none, Solver::Robust, true);
        if let Some(f) = a.wrist.fix {
            assert!(f.env_m.iter().all(|v| v.is_finite()));
        }
        assert!(a.wrist.rejected_receivers.is_empty());
        // Absurd ranges: whatever comes out is finite.
        let wild = Ranges([
            Some(1e-12),
            Some(1e6),
            Some(3.0),
            Some(0.1),
            Some(5.0),
            Some(1e-3),
            Some(2.0),
            Some(7.0),
        ]);
        for solver in [Solver::Lsq, Solver::Robust] {
            let a = refined(&rig, &wild, &wild, solver, true);
            for f in [a.wrist.fix, a.tool.fix].into_iter().flatten() {
                assert!(f.env_m.iter().all(|v| v.is_finite()));
            }
            assert!(a.wrist.residual_m.is_none_or(f64::is_finite));
            assert!(a.fitted_speed_mps.is_none_or(f64::is_finite));
        }
    }

    #[test]
    fn the_chi_square_quantile_is_close_to_the_table() {
        // χ²(0.999) from a table: 1 dof 10.83, 5 dof 20.52, 13 dof 34.53.
        for (dof, table) in [(1.0, 10.83), (5.0, 20.52), (13.0, 34.53)] {
            let q = chi2_999(dof);
            assert!(q >= table && (q - table) / table < 0.04, "{dof}: {q}");
        }
    }

    #[test]
    fn the_three_unknown_path_is_the_general_solver_to_the_bit() {
        // point_least_squares re-states nalgebra's Cholesky path on plain arrays, two receivers
        // side by side, on SSE2 and as scalars: on noisy
        // ranges, with receivers missing and from starts near and far, it must give the
        // generic least_squares's point, residuals and leverages exactly, or fail with it.
        let rig = Rig::default();
        let positions = &rig.geometry.positions_m;
        let mut seed = 5u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let generic_row = |p: &Vector3<f64>, i: usize, range_m: f64| {
            let d = p - positions[i % RECEIVERS];
            let dist = d.norm();
            (dist > 1e-9).then(|| (dist - range_m, d / dist))
        };
        type PointSolver =
            fn(&[Vector3<f64>; RECEIVERS], &Obs, usize, [f64; 3], &mut [f64; 16], &mut [f64; 16]) -> Option<[f64; 3]>;
        let (mut compared, mut failed) = (0, 0);
        for n in 0..3000 {
            let truth = Vector3::new(0.2 + 1.6 * next(), 0.2 + 1.6 * next(), 0.2 + 1.6 * next());
            let a = n % 2;
            let mut obs: Obs = [None; 2 * RECEIVERS];
            for k in 0..RECEIVERS {
                let noise = (next() - 0.5) * if n % 7 == 0 { 0.05 } else { 0.001 };
                if next() > 0.15 {
                    obs[a * RECEIVERS + k] = Some((truth - positions[k]).norm() + noise);
                }
            }
            let spread = if n % 11 == 0 { 1.5 } else { 0.01 };
            let mut p0 = truth + Vector3::new(next() - 0.5, next() - 0.5, next() - 0.5) * spread;
            // Now and then a start on a receiver: no direction there, no fit.
            if n % 97 == 0 {
                p0 = positions[n % RECEIVERS];
            }
            if obs.iter().flatten().count() < 3 {
                continue;
            }
            let (mut res2, mut lev2) = ([0.0; 2 * RECEIVERS], [0.0; 2 * RECEIVERS]);
            let slow = least_squares(&obs, p0, generic_row, Vector3::zeros(), &mut res2, &mut lev2);
            // The lanes on SSE2 (where the target has it) and as plain scalars.
            let paths: [PointSolver; 2] = [point_least_squares::<Native>, point_least_squares::<Scalars>];
            for fast_path in paths {
                let (mut res, mut lev) = ([0.0; 2 * RECEIVERS], [0.0; 2 * RECEIVERS]);
                let fast = fast_path(positions, &obs, a, [p0.x, p0.y, p0.z], &mut res, &mut lev);
                match (fast, slow) {
                    (Some(p), Some(q)) => {
                        assert_eq!(p.map(f64::to_bits), [q.x, q.y, q.z].map(f64::to_bits), "{n}");
                        assert_eq!(res.map(f64::to_bits), res2.map(f64::to_bits), "{n}");
                        assert_eq!(lev.map(f64::to_bits), lev2.map(f64::to_bits), "{n}");
                        compared += 1;
                    }
                    (None, None) => failed += 1,
                    (f, s) => panic!("{n}: {f:?} vs {s:?}"),
                }
            }
        }
        assert!(compared > 4000 && failed > 0, "{compared} {failed}");
    }

    #[test]
    fn the_screen_of_the_linearised_test_decides_as_the_full_test() {
        // worst passes a range whose residual is below the bound at the stated noise
        // without the full test: on fits whose largest residual lies within 1.5% either
        // side of the rejection threshold it must pick what the full test of every range
        // (the deletion formula) picks.
        let sigma_m = 3e-4;
        let full = |fit: &Fitted, obs: &Obs| {
            let mut best: Option<(usize, f64)> = None;
            let kept: Vec<usize> = (0..RECEIVERS).filter(|&i| obs[i].is_some()).collect();
            let dof = kept.len() - 4;
            let rss: f64 = kept.iter().map(|&j| fit.residual[j] * fit.residual[j]).sum();
            for &i in &kept {
                let (e, omh) = (fit.residual[i], 1.0 - fit.leverage[i]);
                let s2 = ((rss - e * e / omh) / dof as f64).max(sigma_m * sigma_m);
                let excess = e.abs() / (s2 * omh).sqrt() / REJECT_T_QUANTILE[dof];
                if excess > 1.0 && best.is_none_or(|(_, b)| excess > b) {
                    best = Some((i, excess));
                }
            }
            best.map(|(i, _)| i)
        };
        let mut seed = 11u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut rejected, mut kept) = (0, 0);
        for n in 0..20000 {
            let heard = 6 + n % 3;
            let mut obs: Obs = [None; 2 * RECEIVERS];
            let mut fit = Fitted {
                x: Params::zeros(),
                residual: [0.0; 2 * RECEIVERS],
                leverage: [0.0; 2 * RECEIVERS],
            };
            for (k, o) in obs.iter_mut().take(heard).enumerate() {
                *o = Some(1.0);
                fit.leverage[k] = 0.05 + 0.5 * next();
                fit.residual[k] = (next() - 0.5) * sigma_m;
            }
            let i = n % heard;
            let bound = REJECT_T_QUANTILE[heard - 4] * sigma_m * (1.0 - fit.leverage[i]).sqrt();
            fit.residual[i] = bound * (0.985 + 0.03 * next()) * if n % 2 == 0 { 1.0 } else { -1.0 };
            let got = worst(&fit, &obs, sigma_m);
            assert_eq!(got, full(&fit, &obs), "{n}");
            if got.is_some() { rejected += 1 } else { kept += 1 }
        }
        assert!(rejected > 5000 && kept > 5000, "{rejected} {kept}");
    }

    #[test]
    fn no_valid_triple_is_no_fix() {
        let rig = Rig::default();
        let r = Ranges([None; 8]);
        let a = average(
            &rig.geometry,
            &rig.base_origin_m,
            &measure(&rig.geometry, &r, &r, 0.005),
        );
        assert_eq!(a.wrist.triples, 0);
        assert!(a.wrist.fix.is_none() && a.tool.fix.is_none());
    }
}
