//! Stage 2, the Averaging Unit (AU, paper §9.2): combines the eight MUs' local sums into
//! the two measured points (eqn 7, over the valid triples only — docs/equations.md §2), their spread,
//! and moves them into the robot base frame (eqn 6 corrected: P_R = P_E − origin).
//!
//! Beyond the paper, [`refine`] takes the eqn-7 points as the start of a
//! Gauss–Newton fit over all valid ranges of the array (`lsq`), and the `robust` solver then
//! rejects the receiver whose leave-one-out studentised residual shows an echo, keeping at
//! least [`MIN_RECEIVERS`], and fits again. With the speed of sound fitted, both arrays are
//! one problem: 16 ranges, 7 unknowns (Q, P1 and the speed).

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

use std::sync::LazyLock;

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

/// Gauss–Newton with the speed of sound from `x0` over the observations `obs`, into `fit`;
/// `active[a]`: array `a` is fitted. `None` on singular normal equations, a point on a
/// receiver, or no convergence. In place: a fit is 312 bytes, and returned by value it was
/// copied twice. (At the nominal speed each array is its own problem: [`fit_points`].)
fn gauss_newton(
    positions: &[Vector3<f64>; RECEIVERS],
    obs: &Obs,
    active: [bool; 2],
    x0: Params,
    fit: &mut Option<Fitted>,
) {
    let params = 3 * active.iter().filter(|&&a| a).count() + 1;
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
    // Parameters not in the problem: a unit diagonal, a zero step.
    let pad = Params::from_fn(|c, _| if c < 6 && !active[c / 3] { 1.0 } else { 0.0 });
    let row = |x: &Params, i, r| row(positions, x, i, r, true);
    if let Some(x) = least_squares(obs, x0, row, pad, &mut f.residual, &mut f.leverage) {
        f.x = x;
    } else {
        *fit = None;
    }
}

/// Both arrays' points side by side, a coordinate a pair: lane `a` array `a`'s.
type Points<P> = [P; 3];

/// A symmetric 3 × 3 matrix in each lane, its lower triangle by rows: 00, 10, 11, 20, 21, 22.
type Sym3<P> = [P; 6];

/// The normal equations of the three-unknown model in each lane: JᵀJ, the gradient JᵀE and
/// the cost EᵀE.
#[derive(Clone, Copy)]
struct Normal<P> {
    jtj: Sym3<P>,
    jte: [P; 3],
    cost: P,
}

/// Two receivers' pairs side by side (receiver 2i's lanes low, 2i + 1's high): the point
/// fits' per-receiver work two receivers at a time, each lane with the pair's operations,
/// so that each lane's result is the pair's to the bit. Masks are bits: `2 · (k % 2) + a`
/// for receiver k and lane a.
trait Wide<P: Pair>: Copy {
    fn join(lo: P, hi: P) -> Self;
    fn halves(self) -> (P, P);
    fn splat(v: f64) -> Self;
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    fn div(self, o: Self) -> Self;
    fn sqrt(self) -> Self;
    /// The lanes > `o`'s (not NaN).
    fn gt_bits(self, o: Self) -> u8;
    /// Each lane whose bit is set, +0.0 where it is not.
    fn keep_bits(self, bits: u8) -> Self;
    /// The lanes by pair lane: `[a][r]` is lane `a` of receiver `2i + r`.
    fn by_lane(self) -> [[f64; 2]; 2];
}

/// The portable pair of pairs.
impl<P: Pair> Wide<P> for [P; 2] {
    #[inline(always)]
    fn join(lo: P, hi: P) -> Self {
        [lo, hi]
    }
    #[inline(always)]
    fn halves(self) -> (P, P) {
        (self[0], self[1])
    }
    #[inline(always)]
    fn splat(v: f64) -> Self {
        [P::splat(v); 2]
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        [self[0].add(o[0]), self[1].add(o[1])]
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        [self[0].sub(o[0]), self[1].sub(o[1])]
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        [self[0].mul(o[0]), self[1].mul(o[1])]
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        [self[0].div(o[0]), self[1].div(o[1])]
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        [self[0].sqrt(), self[1].sqrt()]
    }
    #[inline(always)]
    fn gt_bits(self, o: Self) -> u8 {
        P::bits(self[0].gt(o[0])) | P::bits(self[1].gt(o[1])) << 2
    }
    #[inline(always)]
    fn keep_bits(self, bits: u8) -> Self {
        [
            self[0].keep(P::mask_of(bits & 3)),
            self[1].keep(P::mask_of(bits >> 2 & 3)),
        ]
    }
    #[inline(always)]
    fn by_lane(self) -> [[f64; 2]; 2] {
        let [first, second] = self.map(P::lanes);
        [[first[0], second[0]], [first[1], second[1]]]
    }
}

/// Both bits of a receiver pair's mask folded into the lanes' (bit `a`: array `a`).
#[inline(always)]
fn fold(bits: u8) -> u8 {
    (bits | bits >> 2) & 3
}

/// What the point fits read, a pair of receivers a [`Wide`]: their positions in every
/// lane, both arrays' ranges side by side, and the lanes that hear them (bit `a` of
/// receiver 2i, bit `2 + a` of 2i + 1: array `a` has the range and is fitted).
struct PointObs<W> {
    position_m: [[W; 3]; RECEIVERS / 2],
    range_m: [W; RECEIVERS / 2],
    heard: [u8; RECEIVERS / 2],
}

/// The lanes `a` of `select` where `m` is set, those of `other` elsewhere.
#[inline(always)]
fn merge<P: Pair, const N: usize>(m: P::Mask, select: &[P; N], other: &[P; N]) -> [P; N] {
    std::array::from_fn(|c| P::select(m, select[c], other[c]))
}

/// Receiver `k` seen from both lanes' points `x`: the offsets x − R_k, their squared
/// lengths and the distances, as nalgebra's norm orders the arithmetic.
#[inline(always)]
fn offset<P: Pair, W: Wide<P>>(receiver_m: &[W; 3], x: &[W; 3]) -> ([W; 3], W, W) {
    let d = [
        x[0].sub(receiver_m[0]),
        x[1].sub(receiver_m[1]),
        x[2].sub(receiver_m[2]),
    ];
    let dist2 = d[0].mul(d[0]).add(d[1].mul(d[1])).add(d[2].mul(d[2]));
    (d, dist2, W::splat(0.0).add(dist2).sqrt())
}

/// Receiver `k` seen from both lanes' points `x`: the distances and the directions (the
/// Jacobian rows of |x − R_k|), as nalgebra's norm orders the arithmetic.
#[inline(always)]
fn direction<P: Pair, W: Wide<P>>(receiver_m: &[W; 3], x: &[W; 3]) -> (W, [W; 3]) {
    let (d, _, dist) = offset(receiver_m, x);
    (dist, [d[0].div(dist), d[1].div(dist), d[2].div(dist)])
}

/// The lanes of `heard` whose distance `dist` gives no Jacobian row: within 1e-9 of the
/// receiver (its direction undefined) or NaN.
#[inline(always)]
fn on_receiver<P: Pair, W: Wide<P>>(dist: W, heard: u8) -> u8 {
    fold(!dist.gt_bits(W::splat(1e-9)) & heard)
}

/// [`Normal`] at `x`, and the lanes whose point is on one of the receivers they hear (no
/// fit there). Each lane the general path's arithmetic, receiver after receiver (two at a
/// time, each sum taking receiver 2i's term before 2i + 1's); a receiver a lane does not
/// hear adds +0.0 to its sums, which leaves them as they were (a sum started at +0.0 is
/// never −0.0). `HEARD`: every fitted lane hears every receiver (the common case, no
/// masks).
#[inline(always)]
fn normal_equations<P: Pair, W: Wide<P>, const HEARD: bool>(obs: &PointObs<W>, x: &Points<P>) -> (Normal<P>, u8) {
    let zero = P::splat(0.0);
    let mut n = Normal {
        jtj: [zero; 6],
        jte: [zero; 3],
        cost: zero,
    };
    let x = x.map(|x| W::join(x, x));
    let add = |sum: &mut P, terms: W| {
        let (first, second) = terms.halves();
        *sum = sum.add(first).add(second);
    };
    let mut on = 0;
    for i in 0..RECEIVERS / 2 {
        let (dist, j) = direction(&obs.position_m[i], &x);
        on |= on_receiver(dist, obs.heard[i]);
        let e = dist.sub(obs.range_m[i]);
        let (e, j) = if HEARD {
            (e, j)
        } else {
            let heard = obs.heard[i];
            (e.keep_bits(heard), j.map(|j| j.keep_bits(heard)))
        };
        let products = [
            j[0].mul(j[0]),
            j[1].mul(j[0]),
            j[1].mul(j[1]),
            j[2].mul(j[0]),
            j[2].mul(j[1]),
            j[2].mul(j[2]),
        ];
        for (sum, p) in n.jtj.iter_mut().zip(products) {
            add(sum, p);
        }
        for (sum, j) in n.jte.iter_mut().zip(j) {
            add(sum, j.mul(e));
        }
        add(&mut n.cost, e.mul(e));
    }
    (n, on)
}

/// The lower Cholesky factor of each lane's `m`, and the lanes where it has one (positive
/// definite). The operations, and their order, are those of nalgebra's `Cholesky::new`, so
/// that the fit is the general path's to the bit (`−f·l` added is `f·l` subtracted,
/// exactly).
#[inline(always)]
fn cholesky3<P: Pair>(m: &Sym3<P>) -> (Sym3<P>, u8) {
    let zero = P::splat(0.0);
    let [m00, m10, m11, m20, m21, m22] = *m;
    // nalgebra's test: not zero and a square root (so neither negative nor NaN).
    let mut factored = P::bits(m00.gt(zero));
    let l00 = m00.sqrt();
    let (l10, l20) = (m10.div(l00), m20.div(l00));
    let l11 = m11.sub(l10.mul(l10));
    factored &= P::bits(l11.gt(zero));
    let l11 = l11.sqrt();
    let l21 = m21.sub(l10.mul(l20)).div(l11);
    let l22 = m22.sub(l20.mul(l20)).sub(l21.mul(l21));
    factored &= P::bits(l22.gt(zero));
    ([l00, l10, l11, l20, l21, l22.sqrt()], factored)
}

/// Solves L·Lᵀ·s = b in each lane for the factor of [`cholesky3`], in nalgebra's order of
/// operations (forward substitution by columns, back substitution by dot products from
/// zero; `b − 0.0` is `b` exactly).
#[inline(always)]
fn cholesky3_solve<P: Pair>(l: &Sym3<P>, b: &[P; 3]) -> [P; 3] {
    let zero = P::splat(0.0);
    let [l00, l10, l11, l20, l21, l22] = *l;
    let c0 = b[0].div(l00);
    let c1 = b[1].sub(c0.mul(l10)).div(l11);
    let c2 = b[2].sub(c0.mul(l20)).sub(c1.mul(l21)).div(l22);
    let s2 = c2.div(l22);
    let s1 = c1.sub(zero.add(l21.mul(s2))).div(l11);
    let s0 = c0.sub(zero.add(l10.mul(s1)).add(l20.mul(s2))).div(l00);
    [s0, s1, s2]
}

/// nalgebra's amax in each lane: |·| folded with `if m >= v { m } else { v }`
/// (NaN-propagating as it is).
#[inline(always)]
fn amax<P: Pair>(v: &[P; 3]) -> P {
    v[1..].iter().fold(v[0].abs(), |m, s| {
        let s = s.abs();
        P::select(s.le(m), m, s)
    })
}

/// Gauss–Newton for the points of the arrays in `lanes` (bit `a`: array `a`) from `x0`,
/// side by side, lane by lane [`damped_gauss_newton`]'s iteration on the three-unknown case
/// of [`least_squares`], with the same arithmetic (lower triangle only, no pass through
/// generic matrices): a lane that has converged, or failed, is left as it is while the
/// other goes on. Returns the solutions, the factors of their last normal matrices (at
/// most [`STEP_TOLERANCE`] from them) and the lanes that converged to a finite point.
/// `HEARD` as in [`normal_equations`].
#[inline(always)]
fn points_gauss_newton<P: Pair, W: Wide<P>, const HEARD: bool>(
    obs: &PointObs<W>,
    lanes: u8,
    x0: Points<P>,
) -> (Points<P>, Sym3<P>, u8) {
    let mut x = x0;
    let (mut n, on) = normal_equations::<P, W, HEARD>(obs, &x);
    let mut running = lanes & !on;
    let (mut solution, mut factor, mut done) = (x0, [P::splat(0.0); 6], 0);
    for _ in 0..MAX_ITERATIONS {
        if running == 0 {
            break;
        }
        let (l, factored) = cholesky3(&n.jtj);
        running &= factored;
        // The step is −s: x + t·(−s) is x − t·s exactly.
        let s = cholesky3_solve(&l, &n.jte);
        // Far below a count (0.3 mm): the last step is taken without a line search (t = 1
        // scales it exactly).
        let converged = running & P::bits(P::splat(STEP_TOLERANCE).gt(amax(&s)));
        if converged != 0 {
            let m = P::mask_of(converged);
            solution = merge(m, &std::array::from_fn(|c| x[c].sub(s[c])), &solution);
            factor = merge(m, &l, &factor);
            done |= converged;
            running &= !converged;
        }
        // Halve a step that does not lower the cost (far from the minimum).
        let (mut searching, mut t) = (running, P::splat(1.0));
        for _ in 0..20 {
            if searching == 0 {
                break;
            }
            let trial = std::array::from_fn(|c| x[c].sub(s[c].mul(t)));
            let (n2, on2) = normal_equations::<P, W, HEARD>(obs, &trial);
            let accepted = searching & !on2 & P::bits(n2.cost.le(n.cost));
            if accepted != 0 {
                let m = P::mask_of(accepted);
                x = merge(m, &trial, &x);
                n = Normal {
                    jtj: merge(m, &n2.jtj, &n.jtj),
                    jte: merge(m, &n2.jte, &n.jte),
                    cost: P::select(m, n2.cost, n.cost),
                };
                searching &= !accepted;
            }
            t = t.mul(P::splat(0.5));
        }
        // No step lowers the cost: x is the minimum to rounding (and the normal matrix
        // unchanged, so `l` is its factor).
        if searching != 0 {
            let m = P::mask_of(searching);
            solution = merge(m, &x, &solution);
            factor = merge(m, &l, &factor);
            done |= searching;
            running &= !searching;
        }
    }
    let finite = solution.iter().fold(done, |f, v| f & P::bits(v.finite()));
    (solution, factor, finite)
}

/// What [`fit_points`] finds, per array (bit or index `a`: array `a`).
struct PointFits {
    /// The arrays fitted.
    converged: u8,
    /// Their ranges.
    ranges: [usize; 2],
    /// Their sums of squared residuals, in receiver order (as [`array_residual`] adds them).
    rss_m2: [f64; 2],
    /// Those with a range [`worst_in`]'s screen does not pass: only the full test can tell
    /// whether it goes.
    suspect: u8,
}

/// The point fits of the arrays in `lanes` from their points in `fit.x`, over their
/// observations in `obs`, side by side ([`points_gauss_newton`]); into `fit`, for each
/// array that converged, its point and its residuals and leverages h = J_k (LLᵀ)⁻¹ J_kᵀ
/// (zero where it has no range) at the point, from the factor of the last normal matrix.
/// Not fitted: an array with fewer than three ranges, singular normal equations, a point on
/// a receiver, or no convergence. The screen of the rejection test is [`worst_in`]'s, at
/// the stated noise `sigma_m`, with the same arithmetic.
#[inline(always)]
fn fit_points<P: Pair, W: Wide<P>>(
    positions: &[Vector3<f64>; RECEIVERS],
    obs: &Obs,
    lanes: u8,
    sigma_m: f64,
    fit: &mut Fitted,
) -> PointFits {
    let heard: [u8; RECEIVERS] =
        std::array::from_fn(|k| (u8::from(obs[k].is_some()) | u8::from(obs[RECEIVERS + k].is_some()) << 1) & lanes);
    let ranges = [0, 1].map(|a| heard.iter().filter(|&&h| h & 1 << a != 0).count());
    let lanes = lanes & (u8::from(ranges[0] >= 3) | u8::from(ranges[1] >= 3) << 1);
    let mut fits = PointFits {
        converged: 0,
        ranges,
        rss_m2: [0.0; 2],
        suspect: 0,
    };
    if lanes == 0 {
        return fits;
    }
    let range_m = |k: usize| P::new([obs[k].unwrap_or(0.0), obs[RECEIVERS + k].unwrap_or(0.0)]);
    let obs = PointObs {
        position_m: std::array::from_fn(|i| {
            let (r, s) = (positions[2 * i], positions[2 * i + 1]);
            [
                W::join(P::splat(r.x), P::splat(s.x)),
                W::join(P::splat(r.y), P::splat(s.y)),
                W::join(P::splat(r.z), P::splat(s.z)),
            ]
        }),
        range_m: std::array::from_fn(|i| W::join(range_m(2 * i), range_m(2 * i + 1))),
        heard: std::array::from_fn(|i| heard[2 * i] | heard[2 * i + 1] << 2),
    };
    let x0 = std::array::from_fn(|c| P::new([fit.x[c], fit.x[3 + c]]));
    // Masks only where a fitted array misses a range: +0.0 elsewhere is the value itself
    // (and a lane not fitted is not read).
    let heard_all = heard.iter().all(|&h| h == lanes);
    let (x, l, mut ok) = if heard_all {
        points_gauss_newton::<P, W, true>(&obs, lanes, x0)
    } else {
        points_gauss_newton::<P, W, false>(&obs, lanes, x0)
    };
    // Where no range may go, nothing is screened out (worst_in tests nothing).
    let screen_m2 = P::new(ranges.map(|n| {
        let threshold = reject_threshold(n.saturating_sub(4));
        SCREEN_SHARE * threshold * threshold * sigma_m * sigma_m
    }));
    let wide = |p: P| W::join(p, p);
    let (screen_m2, one, testable_above) = (wide(screen_m2), W::splat(1.0), W::splat(1e-6));
    // h = J_k (LLᵀ)⁻¹ J_kᵀ = |L⁻¹ d_k|² / |d_k|² with J_k = d_k / |d_k|: L⁻¹ by forward
    // substitution with its diagonal's reciprocals, taken once, so a receiver costs one
    // division, not nine (the directions' three and the solve's six). The leverages only
    // decide rejections, and not to the last bit: a range within rounding of the bound is
    // no less doubtful either side of it.
    let [l00, l10, l11, l20, l21, l22] = l;
    let reciprocal = |l: P| wide(P::splat(1.0).div(l));
    let (r00, r11, r22) = (reciprocal(l00), reciprocal(l11), reciprocal(l22));
    let (l10, l20, l21) = (wide(l10), wide(l20), wide(l21));
    let (mut rss, mut suspect) = (P::splat(0.0), 0);
    // By array (index a · 8 + k, as the fit's slots), for the arrays' slots in one copy each.
    let mut e = [0.0; 2 * RECEIVERS];
    let mut h = [0.0; 2 * RECEIVERS];
    let xw = x.map(wide);
    for i in 0..RECEIVERS / 2 {
        let heard = obs.heard[i];
        let (d, dist2, dist) = offset(&obs.position_m[i], &xw);
        ok &= !on_receiver(dist, heard);
        let c0 = d[0].mul(r00);
        let c1 = d[1].sub(l10.mul(c0)).mul(r11);
        let c2 = d[2].sub(l20.mul(c0)).sub(l21.mul(c1)).mul(r22);
        let ek = dist.sub(obs.range_m[i]).keep_bits(heard);
        let hk = c0.mul(c0).add(c1.mul(c1)).add(c2.mul(c2)).div(dist2).keep_bits(heard);
        // An unheard receiver adds +0.0, and receiver 2i's term goes before 2i + 1's: the
        // sum is as array_residual's.
        let e2 = ek.mul(ek);
        let (first, second) = e2.halves();
        rss = rss.add(first).add(second);
        // worst_in's tests: 1 − h ≤ 1e-6 (or NaN) cannot be tested, e² < screen·(1 − h)
        // passes.
        let one_minus_h = one.sub(hk);
        let testable = one_minus_h.gt_bits(testable_above);
        let passes = screen_m2.mul(one_minus_h).gt_bits(e2);
        suspect |= fold(heard & testable & !passes);
        let ([e0, e1], [h0, h1]) = (ek.by_lane(), hk.by_lane());
        let (k0, k1) = (2 * i, RECEIVERS + 2 * i);
        e[k0..k0 + 2].copy_from_slice(&e0);
        e[k1..k1 + 2].copy_from_slice(&e1);
        h[k0..k0 + 2].copy_from_slice(&h0);
        h[k1..k1 + 2].copy_from_slice(&h1);
    }
    let x = x.map(P::lanes);
    for a in (0..2).filter(|&a| ok & 1 << a != 0) {
        for (c, x) in x.iter().enumerate() {
            fit.x[3 * a + c] = x[a];
        }
        let slots = a * RECEIVERS..(a + 1) * RECEIVERS;
        fit.residual[slots.clone()].copy_from_slice(&e[slots.clone()]);
        fit.leverage[slots.clone()].copy_from_slice(&h[slots]);
    }
    let many = u8::from(ranges[0] > MIN_RECEIVERS) | u8::from(ranges[1] > MIN_RECEIVERS) << 1;
    fits.converged = ok;
    fits.rss_m2 = rss.lanes();
    fits.suspect = suspect & ok & many;
    fits
}

/// [`fit_points`] on SSE2's two lanes, a receiver at a time; where the CPU has AVX, two
/// receivers a register in its three-operand encoding ([`fit_points_avx`]): the same
/// operations, in fewer instructions and without the register copies that the
/// two-operand form needs.
fn fit_points_native(
    positions: &[Vector3<f64>; RECEIVERS],
    obs: &Obs,
    lanes: u8,
    sigma_m: f64,
    fit: &mut Fitted,
) -> PointFits {
    #[cfg(target_arch = "x86_64")]
    if crate::fastmath::avx::available() {
        // SAFETY: the CPU has AVX, just tested.
        return unsafe { fit_points_avx(positions, obs, lanes, sigma_m, fit) };
    }
    fit_points::<Native, [Native; 2]>(positions, obs, lanes, sigma_m, fit)
}

/// [`fit_points`] compiled for AVX (no FMA: each operation rounds as SSE2's), two
/// receivers a register ([`Quad`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn fit_points_avx(
    positions: &[Vector3<f64>; RECEIVERS],
    obs: &Obs,
    lanes: u8,
    sigma_m: f64,
    fit: &mut Fitted,
) -> PointFits {
    fit_points::<Native, Quad>(positions, obs, lanes, sigma_m, fit)
}

/// AVX's four f64 lanes as a [`Wide`] of SSE2 pairs.
///
/// SAFETY, for every `unsafe` block here: a [`Quad`] is only made in [`fit_points_avx`],
/// which runs only where the CPU has AVX (tested at run time); the loads are of 32-byte
/// arrays, 32-byte aligned.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct Quad(__m256d);

#[cfg(target_arch = "x86_64")]
impl Wide<Native> for Quad {
    #[inline(always)]
    fn join(lo: Native, hi: Native) -> Self {
        Quad(unsafe { _mm256_set_m128d(hi.0, lo.0) })
    }
    #[inline(always)]
    fn halves(self) -> (Native, Native) {
        // (A type alias names no tuple constructor: the struct form.)
        unsafe {
            (
                Native {
                    0: _mm256_castpd256_pd128(self.0),
                },
                Native {
                    0: _mm256_extractf128_pd::<1>(self.0),
                },
            )
        }
    }
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Quad(unsafe { _mm256_set1_pd(v) })
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Quad(unsafe { _mm256_add_pd(self.0, o.0) })
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Quad(unsafe { _mm256_sub_pd(self.0, o.0) })
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Quad(unsafe { _mm256_mul_pd(self.0, o.0) })
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        Quad(unsafe { _mm256_div_pd(self.0, o.0) })
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Quad(unsafe { _mm256_sqrt_pd(self.0) })
    }
    #[inline(always)]
    fn gt_bits(self, o: Self) -> u8 {
        // Ordered and signalling, as SSE2's cmpgtpd: false for NaN.
        unsafe { _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GT_OS>(self.0, o.0)) as u8 }
    }
    #[inline(always)]
    fn keep_bits(self, bits: u8) -> Self {
        #[repr(C, align(32))]
        struct Masks([[u64; 4]; 16]);
        static MASKS: Masks = Masks({
            let mut m = [[0; 4]; 16];
            let mut b = 0;
            while b < 16 {
                let mut l = 0;
                while l < 4 {
                    if b & 1 << l != 0 {
                        m[b][l] = u64::MAX;
                    }
                    l += 1;
                }
                b += 1;
            }
            m
        });
        unsafe {
            Quad(_mm256_and_pd(
                self.0,
                _mm256_load_pd(MASKS.0[usize::from(bits & 15)].as_ptr().cast()),
            ))
        }
    }
    #[inline(always)]
    fn by_lane(self) -> [[f64; 2]; 2] {
        let mut out = [[0.0; 2]; 2];
        unsafe {
            let (first, second) = (_mm256_castpd256_pd128(self.0), _mm256_extractf128_pd::<1>(self.0));
            // `out[_]` is 16 writable bytes; the unaligned stores ask no alignment.
            _mm_storeu_pd(out[0].as_mut_ptr(), _mm_unpacklo_pd(first, second));
            _mm_storeu_pd(out[1].as_mut_ptr(), _mm_unpackhi_pd(first, second));
        }
        out
    }
}

/// Damped Gauss–Newton from `x0`, [`least_squares`]'s iteration ([`points_gauss_newton`]
/// runs it lane by lane): `eval(x)` gives the normal matrix JᵀJ, the gradient JᵀE and the
/// cost EᵀE at x (`None`: no fit there), `factor(m, g)` the factor of the normal matrix and
/// the step −m⁻¹g (`None`: singular), `amax` a step's largest magnitude and
/// `advance(x, step, t)` x + t · step. Returns the solution and the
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
    let [w, t] = [0, 1].map(|a| worst_in(fit, obs, a, sigma_m));
    // The first of equals: the wrist array's.
    match (w, t) {
        (Some((_, b)), Some((i, excess))) if excess > b => Some(i),
        (None, Some((i, _))) => Some(i),
        (w, _) => w.map(|(i, _)| i),
    }
}

/// [`worst`] within array `a`: the observation and by how much it exceeds its threshold.
fn worst_in(fit: &Fitted, obs: &Obs, a: usize, sigma_m: f64) -> Option<(usize, f64)> {
    let range = a * RECEIVERS..(a + 1) * RECEIVERS;
    let n = obs[range.clone()].iter().filter(|o| o.is_some()).count();
    if n <= MIN_RECEIVERS {
        return None;
    }
    // Three coordinates per array, one range left out.
    let dof = n - 4;
    let threshold = reject_threshold(dof);
    // The variance below is never under σ², so a range with e² < threshold² σ² (1 − h)
    // cannot exceed the threshold: screened with SCREEN_SHARE to spare (the rounding of
    // either side is some 1e-15), most rows test no range fully and need no rss.
    let screen_m2 = SCREEN_SHARE * threshold * threshold * sigma_m * sigma_m;
    let mut rss = None;
    let mut best: Option<(usize, f64)> = None;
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
    best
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
        if fit_speed {
            gauss_newton(positions, &without, active, fit.x, &mut refit);
        } else {
            let f = refit.insert(Fitted {
                x: fit.x,
                residual: [0.0; 2 * RECEIVERS],
                leverage: [0.0; 2 * RECEIVERS],
            });
            if fit_points_native(positions, &without, 1 << a, sigma_m, f).converged == 0 {
                refit = None;
            }
        }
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
    residual_test(rss, n, sigma_m)
}

/// [`chi2_999`] of the n − 3 degrees of freedom of an array's n ranges, n = 4…8 (index n;
/// below 4 unused, n = 4's), worked out once: the residual test takes it twice a row.
static CHI2_999_OF_RANGES: LazyLock<[f64; RECEIVERS + 1]> =
    LazyLock::new(|| std::array::from_fn(|n| chi2_999((n.max(4) - 3) as f64)));

/// RMS residual and the χ² test of `n` ranges whose squared residuals sum to `rss_m2`.
fn residual_test(rss_m2: f64, n: usize, sigma_m: f64) -> (f64, bool) {
    let rms = if n > 0 { (rss_m2 / n as f64).sqrt() } else { 0.0 };
    let excess = n > 3 && {
        let chi2 = CHI2_999_OF_RANGES.get(n).copied();
        rss_m2 > sigma_m * sigma_m * chi2.unwrap_or_else(|| chi2_999((n - 3) as f64))
    };
    (rms, excess)
}

/// The sums of squared range residuals of both arrays' points over their valid ranges (the
/// paper's solver's diagnostic), side by side (lane `a`: point `points_m[a]` and
/// `ranges[a]`), each range's term added in receiver order as one array's sum alone would
/// (an unheard receiver adds +0.0), with the arithmetic of nalgebra's norm; and the
/// ranges' counts.
#[inline(always)]
fn point_rss<P: Pair>(
    positions: &[Vector3<f64>; RECEIVERS],
    points_m: [Vector3<f64>; 2],
    ranges: [&Ranges; 2],
) -> ([f64; 2], [usize; 2]) {
    let x: [P; 3] = std::array::from_fn(|c| P::new([points_m[0][c], points_m[1][c]]));
    let (mut rss, mut n) = (P::splat(0.0), [0, 0]);
    for (k, r) in positions.iter().enumerate() {
        let (range_m, heard) = (ranges.map(|r| r.0[k]), ranges.map(|r| r.0[k].is_some()));
        let d = [
            x[0].sub(P::splat(r.x)),
            x[1].sub(P::splat(r.y)),
            x[2].sub(P::splat(r.z)),
        ];
        let dist = P::splat(0.0)
            .add(d[0].mul(d[0]).add(d[1].mul(d[1])).add(d[2].mul(d[2])))
            .sqrt();
        let e = dist
            .sub(P::new(range_m.map(|r| r.unwrap_or(0.0))))
            .keep(P::mask_of(u8::from(heard[0]) | u8::from(heard[1]) << 1));
        rss = rss.add(e.mul(e));
        (n[0], n[1]) = (n[0] + usize::from(heard[0]), n[1] + usize::from(heard[1]));
    }
    (rss.lanes(), n)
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
        let points = [out.wrist.fix, out.tool.fix].map(|f| f.map(|f| f.env_m));
        let wanted = [points[0].is_some() && !fitted[0], points[1].is_some() && !fitted[1]];
        if !wanted[0] && !wanted[1] {
            return;
        }
        // Both arrays side by side; a lane not wanted is worked out from the origin and
        // not read.
        let (rss, n) = point_rss::<Native>(positions, points.map(Option::unwrap_or_default), ranges);
        for (a, arr) in [&mut out.wrist, &mut out.tool].into_iter().enumerate() {
            if wanted[a] {
                let (rms, excess) = residual_test(rss[a], n[a], sigma_m);
                (arr.residual_m, arr.residual_excess) = (Some(rms), excess);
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
    let mut kept: Obs = [None; 2 * RECEIVERS];
    for a in 0..2 {
        if active[a] {
            kept[a * RECEIVERS..(a + 1) * RECEIVERS].copy_from_slice(&ranges[a].0);
        }
    }
    let mut x0 = Params::zeros();
    for (a, f) in start.iter().enumerate() {
        if let Some(f) = f {
            x0.fixed_rows_mut::<3>(3 * a).copy_from(&f.env_m);
        }
    }
    x0[6] = 1.0;
    // Rejection from `obs` on, with the speed as an unknown, into `fit` (`None` where no
    // fit is made) and the active arrays' `stats` (RMS residual and χ² test);
    // what is rejected is taken out of `obs` and added to `rejected`. All in place: the
    // fit, the ranges and the sets are some 600 bytes, and passed in and out by value they
    // were copied each time.
    let fit_all = |active: [bool; 2],
                   obs: &mut Obs,
                   rejected: &mut [ReceiverSet; 2],
                   mut x: Params,
                   fit: &mut Option<Fitted>,
                   stats: &mut [(f64, bool); 2]| {
        loop {
            gauss_newton(positions, obs, active, x, fit);
            let Some(f) = fit.as_ref() else {
                return;
            };
            if !(1.0 / MAX_SPEED_RATIO..=MAX_SPEED_RATIO).contains(&f.x[6]) {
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
                        .find_map(|a| leave_each_out(positions, f, obs, a, active, true, sigma_m))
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
    // At the nominal speed the two arrays are separate problems, fitted side by side (a lane
    // each, fit_points): one that cannot be fitted leaves the other's fit alone. What the
    // robust AU rejects in an array is taken out of `kept`, and that array fitted again
    // from where its fit ended.
    let mut rejected = [ReceiverSet::default(); 2];
    let mut fitted = [false; 2];
    let mut stats = [(0.0, false); 2];
    let mut fit = Fitted {
        x: x0,
        residual: [0.0; 2 * RECEIVERS],
        leverage: [0.0; 2 * RECEIVERS],
    };
    let mut pending = u8::from(active[0]) | u8::from(active[1]) << 1;
    while pending != 0 {
        let (lanes, fits) = (pending, fit_points_native(positions, &kept, pending, sigma_m, &mut fit));
        for a in (0..2).filter(|&a| lanes & 1 << a != 0) {
            let array = a * RECEIVERS..(a + 1) * RECEIVERS;
            if fits.converged & 1 << a == 0 {
                // The eqn-7 point stands, with nothing rejected.
                pending &= !(1 << a);
                kept[array].fill(None);
                rejected[a] = ReceiverSet::default();
                continue;
            }
            let reject = if settings.solver == Solver::Robust {
                // A large echo can bend the fit so far that the linearised residuals no
                // longer point at it: an array that fails the residual test is tested
                // exactly.
                let suspect = fits.suspect & 1 << a != 0;
                let worst = suspect.then(|| worst_in(&fit, &kept, a, sigma_m)).flatten();
                worst.map(|(i, _)| i).or_else(|| {
                    stats[a] = residual_test(fits.rss_m2[a], fits.ranges[a], sigma_m);
                    let only = [a == 0, a == 1];
                    stats[a]
                        .1
                        .then(|| leave_each_out(positions, &fit, &kept, a, only, false, sigma_m))
                        .flatten()
                })
            } else {
                stats[a] = residual_test(fits.rss_m2[a], fits.ranges[a], sigma_m);
                None
            };
            match reject {
                Some(i) => {
                    kept[i] = None;
                    rejected[a].insert(i % RECEIVERS);
                }
                None => {
                    pending &= !(1 << a);
                    fitted[a] = true;
                }
            }
        }
    }
    let mut x = x0;
    for a in (0..2).filter(|&a| fitted[a]) {
        x.fixed_rows_mut::<3>(3 * a).copy_from(&fit.x.fixed_rows::<3>(3 * a));
    }
    // With the speed fitted, both arrays are one problem, from the echoes found at the
    // nominal speed on (a free scale would absorb part of an echo common to both arrays;
    // the exact test's EXPLAINED_SHARE keeps a wrong temperature from looking like echoes
    // there).
    if settings.fit_speed && fitted.iter().any(|&f| f) {
        // A failed fit leaves what the nominal speed kept and rejected.
        let (mut o, mut r, mut s) = (kept, rejected, stats);
        let mut fit = None;
        fit_all(fitted, &mut o, &mut r, x, &mut fit, &mut s);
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
    fn the_point_fits_side_by_side_are_the_general_solver_to_the_bit() {
        // fit_points re-states nalgebra's Cholesky path on plain arrays, both arrays side by
        // side, on SSE2 and as scalars: on noisy ranges, with receivers missing and from
        // starts near and far (so that one lane goes on while the other has converged or
        // failed), each array must get the generic least_squares's point and residuals
        // exactly and its leverages to rounding, or fail with it, and an array not fitted
        // keeps its slots; the
        // sum of its squared residuals is the residual test's, and an array the screen
        // passes is one the full test rejects nothing of.
        let rig = Rig::default();
        let positions = &rig.geometry.positions_m;
        let mut next = crate::testing::uniform(5);
        let generic_row = |p: &Vector3<f64>, i: usize, range_m: f64| {
            let d = p - positions[i % RECEIVERS];
            let dist = d.norm();
            (dist > 1e-9).then(|| (dist - range_m, d / dist))
        };
        type Solver = fn(&[Vector3<f64>; RECEIVERS], &Obs, u8, f64, &mut Fitted) -> PointFits;
        // The lanes on AVX and SSE2 (where the CPU has them) and as plain scalars.
        let paths: [Solver; 3] = [
            fit_points_native,
            fit_points::<Native, [Native; 2]>,
            fit_points::<Scalars, [Scalars; 2]>,
        ];
        let sigma_m = 3e-4;
        let (mut compared, mut failed, mut suspects) = (0, 0, 0);
        for n in 0..3000 {
            let mut obs: Obs = [None; 2 * RECEIVERS];
            let mut x0 = Params::zeros();
            for a in 0..2 {
                let truth = Vector3::new(0.2 + 1.6 * next(), 0.2 + 1.6 * next(), 0.2 + 1.6 * next());
                for k in 0..RECEIVERS {
                    let noise = (next() - 0.5) * if (n + a) % 7 == 0 { 0.05 } else { 0.001 };
                    if next() > 0.15 {
                        obs[a * RECEIVERS + k] = Some((truth - positions[k]).norm() + noise);
                    }
                }
                // Far starts make Gauss–Newton halve its steps.
                let spread = match (n + 3 * a) % 11 {
                    0 => 1.5,
                    1 | 2 => 8.0,
                    _ => 0.01,
                };
                let mut p0 = truth + Vector3::new(next() - 0.5, next() - 0.5, next() - 0.5) * spread;
                // Now and then a start on a receiver: no direction there, no fit.
                if (n + 5 * a) % 97 == 0 {
                    p0 = positions[n % RECEIVERS];
                }
                x0.fixed_rows_mut::<3>(3 * a).copy_from(&p0);
            }
            let lanes = [3, 1, 2][n % 3];
            // The lanes' leverages are the scalars' to the bit.
            let mut first_leverages = None;
            for fast_path in paths {
                let mut fit = Fitted {
                    x: x0,
                    residual: [7.0; 2 * RECEIVERS],
                    leverage: [7.0; 2 * RECEIVERS],
                };
                let fits = fast_path(positions, &obs, lanes, sigma_m, &mut fit);
                let leverages = fit.leverage.map(f64::to_bits);
                assert_eq!(*first_leverages.get_or_insert(leverages), leverages, "{n}");
                let converged = fits.converged;
                for a in 0..2 {
                    let slots = a * RECEIVERS..(a + 1) * RECEIVERS;
                    let p = fit.x.fixed_rows::<3>(3 * a).into_owned();
                    if lanes & 1 << a == 0 {
                        assert_eq!(converged & 1 << a, 0);
                        assert_eq!(p, x0.fixed_rows::<3>(3 * a), "{n}");
                        assert!(fit.residual[slots.clone()].iter().all(|&e| e == 7.0), "{n}");
                        continue;
                    }
                    let mut own: Obs = [None; 2 * RECEIVERS];
                    own[slots.clone()].copy_from_slice(&obs[slots.clone()]);
                    let (mut res, mut lev) = ([0.0; 2 * RECEIVERS], [0.0; 2 * RECEIVERS]);
                    let p0 = x0.fixed_rows::<3>(3 * a).into_owned();
                    let enough = own.iter().flatten().count() >= 3;
                    let slow =
                        least_squares(&own, p0, generic_row, Vector3::zeros(), &mut res, &mut lev).filter(|_| enough);
                    match (converged & 1 << a != 0, slow) {
                        (true, Some(q)) => {
                            assert_eq!(p.map(f64::to_bits), q.map(f64::to_bits), "{n}");
                            let bits = |v: &[f64]| v.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                            assert_eq!(bits(&fit.residual[slots.clone()]), bits(&res[slots.clone()]), "{n}");
                            // The leverages by L⁻¹'s rows, to rounding (they lie in 0…1).
                            for (h, g) in fit.leverage[slots.clone()].iter().zip(&lev[slots.clone()]) {
                                assert!((h - g).abs() < 1e-13, "{n}: {h} vs {g}");
                            }
                            // The residual test's sum, and the screen: an array not suspect
                            // is one worst_in rejects nothing of.
                            let rss = slots
                                .filter(|&i| own[i].is_some())
                                .fold(0.0, |s, i| s + res[i] * res[i]);
                            assert_eq!(fits.rss_m2[a].to_bits(), rss.to_bits(), "{n}");
                            assert_eq!(fits.ranges[a], own.iter().flatten().count());
                            if fits.suspect & 1 << a == 0 {
                                assert_eq!(worst_in(&fit, &own, a, sigma_m), None, "{n}");
                            } else {
                                suspects += 1;
                            }
                            compared += 1;
                        }
                        (false, None) => failed += 1,
                        (f, s) => panic!("{n} array {a}: {f:?} vs {s:?}"),
                    }
                }
            }
        }
        assert!(
            compared > 6000 && failed > 20 && suspects > 200,
            "{compared} {failed} {suspects}"
        );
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
        let mut next = crate::testing::uniform(11);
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
    fn the_paper_residuals_side_by_side_are_each_arrays_own_to_the_bit() {
        // point_rss adds both arrays' squared range residuals in lanes: each lane must be the
        // plain sum over that array's valid ranges of (|p − R_k| − r_k)², in receiver order,
        // with the count of its ranges, on SSE2 and as scalars.
        let rig = Rig::default();
        let positions = &rig.geometry.positions_m;
        let mut next = crate::testing::uniform(23);
        type Rss = fn(&[Vector3<f64>; RECEIVERS], [Vector3<f64>; 2], [&Ranges; 2]) -> ([f64; 2], [usize; 2]);
        let paths: [Rss; 2] = [point_rss::<Native>, point_rss::<Scalars>];
        for n in 0..2000 {
            let points = [0, 1].map(|_| Vector3::new(2.0 * next(), 2.0 * next(), 2.0 * next()));
            let ranges = [0, 1].map(|a| {
                Ranges(std::array::from_fn(|k| {
                    ((n + k + a) % 5 != 0).then(|| (points[a] - positions[k]).norm() + (next() - 0.5) * 0.01)
                }))
            });
            let expected = [0, 1].map(|a| {
                let mut rss = 0.0;
                let mut count = 0;
                for (k, r) in ranges[a].0.iter().enumerate() {
                    if let Some(r) = r {
                        rss += ((points[a] - positions[k]).norm() - r).powi(2);
                        count += 1;
                    }
                }
                (rss, count)
            });
            for path in paths {
                let (rss, count) = path(positions, points, [&ranges[0], &ranges[1]]);
                for a in 0..2 {
                    assert_eq!(rss[a].to_bits(), expected[a].0.to_bits(), "{n} {a}");
                    assert_eq!(count[a], expected[a].1, "{n} {a}");
                }
            }
        }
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
