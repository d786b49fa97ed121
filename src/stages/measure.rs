//! Stage 1, the Measurement Unit (MU, paper §9.2): one per corner of the box. From the
//! ranges of its four receivers it trilaterates its up to three triples, for both arrays,
//! and sends on only local sums and counts (the paper's local averaging).

use nalgebra::Vector3;

use crate::rig::{Geometry, LanePair, RECEIVERS, Triple, TripleLanes, slot};
use crate::sensor::{Heard, Ranges};

/// Local sums of one corner for one array: what an MU sends to the AU.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PointSums {
    /// Σ of the triple estimates, environment frame, metres.
    pub sum_m: Vector3<f64>,
    /// Σ |estimate − box centre|², m² (for the spread; about the box centre, near the
    /// data, to keep the later difference of squares well conditioned).
    pub sum_sq_m2: f64,
    /// Triples whose three receivers were valid and whose ranges agreed.
    pub used: u8,
    /// Triples whose three receivers were valid but whose ranges disagreed beyond the
    /// tolerance (no real intersection).
    pub rejected: u8,
}

impl PointSums {
    /// The local average (the paper's per-corner C1…C8 of Figure 18), if any triple was used.
    pub fn mean_m(&self) -> Option<Vector3<f64>> {
        (self.used > 0).then(|| self.sum_m / f64::from(self.used))
    }
}

/// What one MU produces for a sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CornerMeasurement {
    pub wrist: PointSums,
    pub tool: PointSums,
}

/// The result of trilaterating one triple.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Trilateration {
    /// The intersection on the inner side of the triple's plane, environment frame.
    Point(Vector3<f64>),
    /// The three spheres miss each other by more than the tolerance.
    Inconsistent { miss_m: f64 },
}

/// Closed-form intersection of three spheres centred on the triple's receivers (eqns 3–5
/// generalised to any triangle; docs/equations.md §2 eqn 5: z = +√(r1² − x² − y²) on the inner side).
/// A radicand that is negative by less than `tolerance_m` of range disagreement is clamped
/// to 0; beyond it the triple is inconsistent.
// Inlined: 48 calls a sample, and a call passing the ranges through memory stalls on
// store forwarding.
#[inline(always)]
pub fn trilaterate(t: &Triple, r: [f64; 3], tolerance_m: f64) -> Trilateration {
    let [r1, r2, r3] = r;
    // Eqn 3 (x along the first edge), eqn 4 generalised (the second receiver need not be
    // at a right angle), eqn 5 corrected.
    let x = (r1 * r1 - r2 * r2 + t.d2_m2) * t.inv_2d_per_m;
    let y = (r1 * r1 - r3 * r3 + t.ij2_m2 - 2.0 * t.i_m * x) * t.inv_2j_per_m;
    let h2 = r1 * r1 - x * x - y * y;
    let h = if h2 >= 0.0 {
        h2.sqrt()
    } else {
        // How far sphere 1 misses the radical line of the three: a range disagreement.
        let miss_m = x.hypot(y) - r1;
        if miss_m > tolerance_m {
            return Trilateration::Inconsistent { miss_m };
        }
        0.0
    };
    let p = t.origin_m + t.ex * x + t.ey * y + t.ez * h;
    if !p.iter().all(|c| c.is_finite()) {
        // Only absurd ranges get here (overflow); they are no position.
        return Trilateration::Inconsistent { miss_m: f64::INFINITY };
    }
    Trilateration::Point(p)
}

/// Both arrays' ranges as the MUs read them: per receiver the squared ranges of the wrist
/// and the tool array side by side (one load for a triple's receiver, both arrays), each
/// array's ranges, and which triples each heard.
struct Both<'a> {
    /// (wrist, tool) squared ranges per receiver, m², 0 where blocked.
    sq_m2: [LanePair; RECEIVERS],
    /// Each array's ranges and valid receivers: (wrist, tool).
    arrays: [&'a Heard; 2],
    /// Bit 2k + a set where array a heard all three receivers of slot k (see
    /// [`TripleLanes::heard`]).
    heard: u64,
}

impl Both<'_> {
    fn of<'a>(lanes: &TripleLanes, wrist: &'a Heard, tool: &'a Heard) -> Both<'a> {
        let (w, t) = (&wrist.range_m, &tool.range_m);
        Both {
            sq_m2: std::array::from_fn(|k| LanePair([w[k] * w[k], t[k] * t[k]])),
            arrays: [wrist, tool],
            heard: lanes.heard[usize::from(wrist.valid)] | lanes.heard[usize::from(tool.valid)] << 1,
        }
    }
}

/// Two f64 lanes operated on side by side: here (wrist, tool), in the AU two receivers.
/// Each lane's operations are the scalar IEEE ones, so a lane's result is the scalar
/// computation's to the bit.
pub(super) trait Pair: Copy {
    /// A lane mask: all ones or all zeros per lane.
    type Mask: Copy;
    fn load(v: &LanePair) -> Self;
    fn new(v: [f64; 2]) -> Self;
    fn splat(v: f64) -> Self;
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    fn div(self, o: Self) -> Self;
    fn sqrt(self) -> Self;
    /// Lanes ≥ 0 (not NaN).
    fn non_negative(self) -> Self::Mask;
    /// Lanes > `o`'s (not NaN).
    fn gt(self, o: Self) -> Self::Mask;
    /// Lanes neither infinite nor NaN.
    fn finite(self) -> Self::Mask;
    /// Each lane where `m` is set, +0.0 where it is not.
    fn keep(self, m: Self::Mask) -> Self;
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// Bit `l` set where lane `l` is.
    fn bits(m: Self::Mask) -> u8;
    /// The mask whose lane `l` is set where bit `l` is.
    fn mask_of(bits: u8) -> Self::Mask;
    fn lanes(self) -> [f64; 2];
    /// |·| of each lane (the sign bit cleared).
    fn abs(self) -> Self;
    /// Lanes ≤ `o`'s (not NaN).
    fn le(self, o: Self) -> Self::Mask;
    /// `a`'s lanes where `m` is set, `b`'s where it is not.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
}

/// The portable pair: two scalars.
#[derive(Clone, Copy)]
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
pub(super) struct Scalars([f64; 2]);

impl Pair for Scalars {
    type Mask = [bool; 2];
    #[inline(always)]
    fn load(v: &LanePair) -> Self {
        Scalars(v.0)
    }
    #[inline(always)]
    fn new(v: [f64; 2]) -> Self {
        Scalars(v)
    }
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Scalars([v; 2])
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Scalars([self.0[0] + o.0[0], self.0[1] + o.0[1]])
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Scalars([self.0[0] - o.0[0], self.0[1] - o.0[1]])
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Scalars([self.0[0] * o.0[0], self.0[1] * o.0[1]])
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        Scalars([self.0[0] / o.0[0], self.0[1] / o.0[1]])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Scalars(self.0.map(f64::sqrt))
    }
    #[inline(always)]
    fn non_negative(self) -> [bool; 2] {
        self.0.map(|v| v >= 0.0)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> [bool; 2] {
        [self.0[0] > o.0[0], self.0[1] > o.0[1]]
    }
    #[inline(always)]
    fn finite(self) -> [bool; 2] {
        self.0.map(f64::is_finite)
    }
    #[inline(always)]
    fn keep(self, m: [bool; 2]) -> Self {
        Scalars([0, 1].map(|l| if m[l] { self.0[l] } else { 0.0 }))
    }
    #[inline(always)]
    fn and(a: [bool; 2], b: [bool; 2]) -> [bool; 2] {
        [a[0] && b[0], a[1] && b[1]]
    }
    #[inline(always)]
    fn bits(m: [bool; 2]) -> u8 {
        u8::from(m[0]) | u8::from(m[1]) << 1
    }
    #[inline(always)]
    fn mask_of(bits: u8) -> [bool; 2] {
        [bits & 1 != 0, bits & 2 != 0]
    }
    #[inline(always)]
    fn lanes(self) -> [f64; 2] {
        self.0
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Scalars(self.0.map(f64::abs))
    }
    #[inline(always)]
    fn le(self, o: Self) -> [bool; 2] {
        [self.0[0] <= o.0[0], self.0[1] <= o.0[1]]
    }
    #[inline(always)]
    fn select(m: [bool; 2], a: Self, b: Self) -> Self {
        Scalars([0, 1].map(|l| if m[l] { a.0[l] } else { b.0[l] }))
    }
}

/// SSE2's two f64 lanes: part of every x86-64 CPU, so no target flag is needed.
///
/// SAFETY, for every `unsafe` block here: the intrinsics need SSE2, which every x86-64 CPU
/// has (it is in the baseline target), and the loads and stores are of 16-byte arrays.
#[cfg(target_arch = "x86_64")]
mod sse2 {
    use std::arch::x86_64::*;

    use crate::rig::LanePair;

    #[derive(Clone, Copy)]
    pub(in crate::stages) struct Sse2(pub(in crate::stages) __m128d);

    impl super::Pair for Sse2 {
        type Mask = __m128d;
        #[inline(always)]
        fn load(v: &LanePair) -> Self {
            // `v` is 16 readable bytes, 16-byte aligned.
            Sse2(unsafe { _mm_load_pd(v.0.as_ptr()) })
        }
        #[inline(always)]
        fn new(v: [f64; 2]) -> Self {
            // `v` is 16 readable bytes; the unaligned load asks no alignment.
            Sse2(unsafe { _mm_loadu_pd(v.as_ptr()) })
        }
        #[inline(always)]
        fn splat(v: f64) -> Self {
            Sse2(unsafe { _mm_set1_pd(v) })
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            Sse2(unsafe { _mm_add_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            Sse2(unsafe { _mm_sub_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            Sse2(unsafe { _mm_mul_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn div(self, o: Self) -> Self {
            Sse2(unsafe { _mm_div_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            Sse2(unsafe { _mm_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn non_negative(self) -> __m128d {
            // An ordered comparison: false for NaN, as `v >= 0.0` is.
            unsafe { _mm_cmpge_pd(self.0, _mm_setzero_pd()) }
        }
        #[inline(always)]
        fn gt(self, o: Self) -> __m128d {
            // Ordered: false for NaN, as `>` is.
            unsafe { _mm_cmpgt_pd(self.0, o.0) }
        }
        #[inline(always)]
        fn finite(self) -> __m128d {
            unsafe {
                let abs = _mm_and_pd(self.0, _mm_castsi128_pd(_mm_set1_epi64x(i64::MAX)));
                _mm_cmplt_pd(abs, _mm_set1_pd(f64::INFINITY))
            }
        }
        #[inline(always)]
        fn keep(self, m: __m128d) -> Self {
            Sse2(unsafe { _mm_and_pd(self.0, m) })
        }
        #[inline(always)]
        fn and(a: __m128d, b: __m128d) -> __m128d {
            unsafe { _mm_and_pd(a, b) }
        }
        #[inline(always)]
        fn bits(m: __m128d) -> u8 {
            // Two bits.
            unsafe { _mm_movemask_pd(m) as u8 }
        }
        #[inline(always)]
        fn mask_of(bits: u8) -> __m128d {
            #[repr(C, align(16))]
            struct Masks([[u64; 2]; 4]);
            static MASKS: Masks = Masks([[0, 0], [u64::MAX, 0], [0, u64::MAX], [u64::MAX, u64::MAX]]);
            // `MASKS.0[_]` is 16 readable bytes, 16-byte aligned.
            unsafe { _mm_load_pd(MASKS.0[usize::from(bits & 3)].as_ptr().cast()) }
        }
        #[inline(always)]
        fn lanes(self) -> [f64; 2] {
            let mut out = [0.0; 2];
            // `out` is 16 writable bytes; the unaligned store asks no alignment.
            unsafe { _mm_storeu_pd(out.as_mut_ptr(), self.0) };
            out
        }
        #[inline(always)]
        fn abs(self) -> Self {
            Sse2(unsafe { _mm_and_pd(self.0, _mm_castsi128_pd(_mm_set1_epi64x(i64::MAX))) })
        }
        #[inline(always)]
        fn le(self, o: Self) -> __m128d {
            // Ordered: false for NaN, as `<=` is.
            unsafe { _mm_cmple_pd(self.0, o.0) }
        }
        #[inline(always)]
        fn select(m: __m128d, a: Self, b: Self) -> Self {
            Sse2(unsafe { _mm_or_pd(_mm_and_pd(m, a.0), _mm_andnot_pd(m, b.0)) })
        }
    }
}

/// AVX's four f64 lanes, on CPUs that have it (tested at run time): the MUs run in pairs
/// of corners (2p, 2p + 1), one triple of both corners for both arrays at a time, lanes
/// (corner 2p wrist, 2p tool, 2p + 1 wrist, 2p + 1 tool), so that each lane's sums are
/// added in triple order with no lane crossing. Plain per-lane IEEE operations, no FMA, in
/// [`trilaterate`]'s order: each lane's result is the scalar computation's to the bit.
#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;

    use nalgebra::Vector3;

    use super::sse2::Sse2;
    use super::{Both, CornerMeasurement, PointSums, corner_checked};
    use crate::rig::{LanePair, RECEIVERS, TRIPLES, TripleLanes};

    /// Lane l all ones where bit l of the index is set.
    #[repr(C, align(32))]
    struct Masks([[u64; 4]; 16]);
    static MASKS: Masks = Masks({
        let mut t = [[0; 4]; 16];
        let mut i = 0;
        while i < 16 {
            let mut l = 0;
            while l < 4 {
                t[i][l] = if i >> l & 1 != 0 { u64::MAX } else { 0 };
                l += 1;
            }
            i += 1;
        }
        t
    });

    /// Bit l of the index moved to bit 2l: added up, each lane's count of triples (at most
    /// three) in a 2-bit field of its own.
    const SPREAD: [u8; 16] = {
        let mut t = [0; 16];
        let mut i = 0;
        while i < 16 {
            t[i] = (i & 1 | (i & 2) << 1 | (i & 4) << 2 | (i & 8) << 3) as u8;
            i += 1;
        }
        t
    };

    /// Slots k and k + 1 of `v` side by side.
    ///
    /// # Safety
    ///
    /// The CPU must have AVX (see [`triple_pair`]).
    #[inline(always)]
    unsafe fn two(v: &[LanePair; TRIPLES], k: usize) -> __m256d {
        // 32 contiguous bytes (`LanePair` is 16 bytes, without padding, and the slice
        // checks k + 1 < TRIPLES).
        let two = &v[k..k + 2];
        // SAFETY: the CPU has AVX; `two` is 32 readable bytes, and the unaligned load asks
        // no alignment.
        unsafe { _mm256_loadu_pd(two.as_ptr().cast()) }
    }

    /// Component `c` of slots k and k + 1's points: origin + ex·x + ey·y + ez·h, in that
    /// order (as [`super::point_component`]).
    ///
    /// # Safety
    ///
    /// The CPU must have AVX (see [`triple_pair`]).
    #[inline(always)]
    unsafe fn point(lanes: &TripleLanes, c: usize, k: usize, x: __m256d, y: __m256d, h: __m256d) -> __m256d {
        // SAFETY: the CPU has AVX.
        unsafe {
            let p = _mm256_add_pd(two(&lanes.origin_m[c], k), _mm256_mul_pd(two(&lanes.ex[c], k), x));
            let p = _mm256_add_pd(p, _mm256_mul_pd(two(&lanes.ey[c], k), y));
            _mm256_add_pd(p, _mm256_mul_pd(two(&lanes.ez[c], k), h))
        }
    }

    /// Triple t of corners 2p and 2p + 1 (slots k and k + 1, k = slot(2p, t)) for both
    /// arrays, added to the pair's sums (Σx, Σy, Σz, Σ|d|²) where the lane heard the triple
    /// and its spheres meet: [`super::triple_sums`] (without the test of each point) four
    /// lanes at once. `hears`: the lanes (bits) that heard the triple; `r`: the squared
    /// ranges of its three receivers, corner 2p's low. Returns the lanes that heard the
    /// triple but whose spheres miss (h² < 0, or NaN): their corner is taken again by
    /// [`corner_checked`], which tests the miss against the tolerance.
    ///
    /// # Safety
    ///
    /// The CPU must have AVX. Not an AVX function itself, so that it can be inlined
    /// always, as it must be (one call a triple was dearer than its work): called only
    /// from AVX functions, into which it is inlined.
    #[inline(always)]
    unsafe fn triple_pair(
        lanes: &TripleLanes,
        k: usize,
        hears: u8,
        r: [__m256d; 3],
        centre: &[__m256d; 3],
        sum: &mut [__m256d; 4],
    ) -> u8 {
        // SAFETY: the CPU has AVX (this function's contract); the load is commented below.
        unsafe {
            // No closure or array `map` here or below: in a function that is not an AVX
            // one they were not inlined (a call each).
            let [r1, r2, r3] = r;
            // Eqns 3–5 as in `trilaterate` and `triple_sums`.
            let x = _mm256_mul_pd(
                _mm256_add_pd(_mm256_sub_pd(r1, r2), two(&lanes.d2_m2, k)),
                two(&lanes.inv_2d_per_m, k),
            );
            let y = _mm256_mul_pd(
                _mm256_sub_pd(
                    _mm256_add_pd(_mm256_sub_pd(r1, r3), two(&lanes.ij2_m2, k)),
                    _mm256_mul_pd(two(&lanes.two_i_m, k), x),
                ),
                two(&lanes.inv_2j_per_m, k),
            );
            let h2 = _mm256_sub_pd(_mm256_sub_pd(r1, _mm256_mul_pd(x, x)), _mm256_mul_pd(y, y));
            // Ordered: false for NaN, as `h2 >= 0.0` is.
            let meets = _mm256_cmp_pd::<_CMP_GE_OQ>(h2, _mm256_setzero_pd());
            let h = _mm256_and_pd(_mm256_sqrt_pd(h2), meets);
            let meets_bits = _mm256_movemask_pd(meets) as u8;
            let ok_bits = hears & meets_bits;
            // `MASKS.0[_]` is 32 readable bytes, 32-byte aligned.
            let ok = _mm256_load_pd(MASKS.0[usize::from(ok_bits & 15)].as_ptr().cast());
            let p = [
                point(lanes, 0, k, x, y, h),
                point(lanes, 1, k, x, y, h),
                point(lanes, 2, k, x, y, h),
            ];
            let d = [
                _mm256_sub_pd(p[0], centre[0]),
                _mm256_sub_pd(p[1], centre[1]),
                _mm256_sub_pd(p[2], centre[2]),
            ];
            let d2 = _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(d[0], d[0]), _mm256_mul_pd(d[1], d[1])),
                _mm256_mul_pd(d[2], d[2]),
            );
            sum[0] = _mm256_add_pd(sum[0], _mm256_and_pd(p[0], ok));
            sum[1] = _mm256_add_pd(sum[1], _mm256_and_pd(p[1], ok));
            sum[2] = _mm256_add_pd(sum[2], _mm256_and_pd(p[2], ok));
            sum[3] = _mm256_add_pd(sum[3], _mm256_and_pd(d2, ok));
            hears & !meets_bits
        }
    }

    /// Corners 2p and 2p + 1 into `out`: their three triples by [`triple_pair`], and a
    /// corner again by [`corner_checked`] (the tolerance test of each miss, and the test of
    /// each point) where a triple's spheres miss or its sums are not finite.
    #[target_feature(enable = "avx")]
    #[inline]
    fn corner_pair_into(
        lanes: &TripleLanes,
        p: usize,
        both: &Both,
        centre: &[__m256d; 3],
        centre_m: &Vector3<f64>,
        tolerance_m: f64,
        out: &mut [CornerMeasurement; RECEIVERS],
    ) {
        // Bit 4t + l: lane l heard triple t.
        let heard = (both.heard >> (12 * p)) as u16;
        // The triples' first receiver is their corner: receivers 2p and 2p + 1, adjacent.
        let corners = &both.sq_m2[2 * p..2 * p + 2];
        // SAFETY: `corners` is 32 readable bytes; the unaligned load asks no alignment.
        let r1 = unsafe { _mm256_loadu_pd(corners.as_ptr().cast()) };
        // A corner's triples are (corner, nx, ny), (corner, nx, nz) and (corner, ny, nz),
        // its neighbours by axis (`Geometry::triples`): three loads of each corner's
        // neighbours' squared ranges serve its three triples.
        let (t0, t1) = (
            &lanes.receivers[6 * p..6 * p + 2],
            &lanes.receivers[6 * p + 2..6 * p + 4],
        );
        let neighbours = |lo: usize, hi: usize| {
            let (lo, hi) = (&both.sq_m2[lo % RECEIVERS], &both.sq_m2[hi % RECEIVERS]);
            // SAFETY: each `LanePair` is 16 readable bytes, 16-byte aligned.
            unsafe { _mm256_set_m128d(_mm_load_pd(hi.0.as_ptr()), _mm_load_pd(lo.0.as_ptr())) }
        };
        let nx = neighbours(t0[0][1], t0[1][1]);
        let ny = neighbours(t0[0][2], t0[1][2]);
        let nz = neighbours(t1[0][2], t1[1][2]);
        let mut sum = [_mm256_setzero_pd(); 4];
        let mut misses = 0u8;
        // The three triples written out, not looped over (nor a closure, which was not
        // inlined): each at constant offsets, with its receivers in registers.
        let hears = [heard as u8 & 15, (heard >> 4) as u8 & 15, (heard >> 8) as u8 & 15];
        // SAFETY (each `triple_pair`): this function runs only on CPUs with AVX.
        if hears[0] != 0 {
            misses |= unsafe { triple_pair(lanes, 6 * p, hears[0], [r1, nx, ny], centre, &mut sum) };
        }
        if hears[1] != 0 {
            misses |= unsafe { triple_pair(lanes, 6 * p + 2, hears[1], [r1, nx, nz], centre, &mut sum) };
        }
        if hears[2] != 0 {
            misses |= unsafe { triple_pair(lanes, 6 * p + 4, hears[2], [r1, ny, nz], centre, &mut sum) };
        }
        // Each lane's count of heard triples in a 2-bit field, lane l at bits 2l (see
        // `SPREAD`): where no sphere misses, each is used (a corner with a miss is taken
        // again).
        let used = SPREAD[usize::from(hears[0])] + SPREAD[usize::from(hears[1])] + SPREAD[usize::from(hears[2])];
        let abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(i64::MAX));
        let finite =
            |v: __m256d| _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_and_pd(v, abs_mask), _mm256_set1_pd(f64::INFINITY));
        let finite = _mm256_movemask_pd(_mm256_and_pd(
            _mm256_and_pd(finite(sum[0]), finite(sum[1])),
            finite(sum[2]),
        ));
        // Transposed: each lane's (Σx, Σy, Σz, Σ|d|²) together.
        let (xy_lo, xy_hi) = (_mm256_unpacklo_pd(sum[0], sum[1]), _mm256_unpackhi_pd(sum[0], sum[1]));
        let (zs_lo, zs_hi) = (_mm256_unpacklo_pd(sum[2], sum[3]), _mm256_unpackhi_pd(sum[2], sum[3]));
        let by_lane = [
            _mm256_permute2f128_pd::<0x20>(xy_lo, zs_lo),
            _mm256_permute2f128_pd::<0x20>(xy_hi, zs_hi),
            _mm256_permute2f128_pd::<0x31>(xy_lo, zs_lo),
            _mm256_permute2f128_pd::<0x31>(xy_hi, zs_hi),
        ];
        let sums = |l: usize| {
            let mut v = [0.0; 4];
            // SAFETY: `v` is 32 writable bytes; the unaligned store asks no alignment.
            unsafe { _mm256_storeu_pd(v.as_mut_ptr(), by_lane[l]) };
            PointSums {
                sum_m: Vector3::new(v[0], v[1], v[2]),
                sum_sq_m2: v[3],
                used: used >> (2 * l) & 3,
                rejected: 0,
            }
        };
        let [c0, c1] = [2 * p, 2 * p + 1];
        out[c0] = CornerMeasurement {
            wrist: sums(0),
            tool: sums(1),
        };
        out[c1] = CornerMeasurement {
            wrist: sums(2),
            tool: sums(3),
        };
        let again = misses | !finite as u8;
        if again & 0b0011 != 0 {
            corner_checked::<Sse2>(lanes, c0, both, centre_m, tolerance_m, &mut out[c0]);
        }
        if again & 0b1100 != 0 {
            corner_checked::<Sse2>(lanes, c1, both, centre_m, tolerance_m, &mut out[c1]);
        }
    }

    /// All eight MUs into `out`, by [`corner_pair_into`].
    #[target_feature(enable = "avx")]
    pub(super) fn measure_into(
        lanes: &TripleLanes,
        both: &Both,
        centre_m: &Vector3<f64>,
        tolerance_m: f64,
        out: &mut [CornerMeasurement; RECEIVERS],
    ) {
        let centre = [
            _mm256_set1_pd(centre_m.x),
            _mm256_set1_pd(centre_m.y),
            _mm256_set1_pd(centre_m.z),
        ];
        for p in 0..RECEIVERS / 2 {
            corner_pair_into(lanes, p, both, &centre, centre_m, tolerance_m, out);
        }
    }
}

/// The pair the MUs and the AU run on.
#[cfg(target_arch = "x86_64")]
pub(super) type Native = sse2::Sse2;
#[cfg(not(target_arch = "x86_64"))]
pub(super) type Native = Scalars;

/// The lanes (bits) of a triple whose spheres do not meet (h² < 0, or NaN) that stay within
/// `tolerance_m` of range disagreement: [`trilaterate`]'s test, how far sphere 1 misses the
/// radical line of the three. Rare, so out of line.
#[cold]
#[inline(never)]
fn within_tolerance(x: [f64; 2], y: [f64; 2], r1_m: [f64; 2], tolerance_m: f64) -> u8 {
    // Not `<=`: a NaN miss is not rejected here (trilaterate's test), the finite check is
    // what rejects it.
    let within = |l: usize| {
        u8::from((x[l].hypot(y[l]) - r1_m[l]).partial_cmp(&tolerance_m) != Some(std::cmp::Ordering::Greater))
    };
    within(0) | within(1) << 1
}

/// Component `c` of triple `k`'s point: origin + ex·x + ey·y + ez·h, in that order.
#[inline(always)]
fn point_component<P: Pair>(lanes: &TripleLanes, c: usize, k: usize, x: P, y: P, h: P) -> P {
    P::load(&lanes.origin_m[c][k])
        .add(P::load(&lanes.ex[c][k]).mul(x))
        .add(P::load(&lanes.ey[c][k]).mul(y))
        .add(P::load(&lanes.ez[c][k]).mul(h))
}

/// Triple `k` of a corner for both arrays, added to the corner's sums: [`corner_sums`]'s
/// step. Returns the lanes (bits) that heard the triple and those whose point was added.
#[inline(always)]
fn triple_sums<P: Pair, const CHECK_FINITE: bool>(
    lanes: &TripleLanes,
    k: usize,
    both: &Both,
    centre: &[P; 3],
    tolerance_m: f64,
    sum: &mut [P; 3],
    sum_sq: &mut P,
) -> (u8, u8) {
    let hears = (both.heard >> (2 * k)) as u8 & 0b11;
    if hears == 0 {
        return (0, 0);
    }
    let [i, j, n] = lanes.receivers[k].map(|r| r % RECEIVERS);
    let (r1, r2, r3) = (
        P::load(&both.sq_m2[i]),
        P::load(&both.sq_m2[j]),
        P::load(&both.sq_m2[n]),
    );
    // Eqns 3–5 as in `trilaterate`.
    let x = r1
        .sub(r2)
        .add(P::load(&lanes.d2_m2[k]))
        .mul(P::load(&lanes.inv_2d_per_m[k]));
    let y = r1
        .sub(r3)
        .add(P::load(&lanes.ij2_m2[k]))
        .sub(P::load(&lanes.two_i_m[k]).mul(x))
        .mul(P::load(&lanes.inv_2j_per_m[k]));
    let h2 = r1.sub(x.mul(x)).sub(y.mul(y));
    let meets = h2.non_negative();
    let h = h2.sqrt().keep(meets);
    let meets_bits = P::bits(meets);
    let mut ok_bits = hears & meets_bits;
    if ok_bits != hears {
        let r1_m = [both.arrays[0].range_m[i], both.arrays[1].range_m[i]];
        ok_bits = hears & (meets_bits | within_tolerance(x.lanes(), y.lanes(), r1_m, tolerance_m));
    }
    let p = [
        point_component(lanes, 0, k, x, y, h),
        point_component(lanes, 1, k, x, y, h),
        point_component(lanes, 2, k, x, y, h),
    ];
    let ok = if CHECK_FINITE {
        // Only absurd ranges give a non-finite point (overflow); they are no position.
        let finite = P::and(P::and(p[0].finite(), p[1].finite()), p[2].finite());
        P::and(P::mask_of(ok_bits), finite)
    } else {
        P::mask_of(ok_bits)
    };
    let d = [p[0].sub(centre[0]), p[1].sub(centre[1]), p[2].sub(centre[2])];
    for c in 0..3 {
        sum[c] = sum[c].add(p[c].keep(ok));
    }
    *sum_sq = sum_sq.add(d[0].mul(d[0]).add(d[1].mul(d[1])).add(d[2].mul(d[2])).keep(ok));
    (hears, P::bits(ok))
}

/// One MU: corner `corner`'s three triples for both arrays, lane by lane (wrist, tool).
/// Each lane is [`trilaterate`]'s arithmetic in its order, so each triple's point is
/// trilaterate's to the bit, and the sums add them in triple order as one at a time would;
/// a lane whose triple was not heard, or whose spheres miss, adds +0.0 (which changes no
/// sum that started at +0.0) and is counted instead. Into `out`, in place (a return by
/// value was copied on). `CHECK_FINITE`: each point is tested for overflow (trilaterate's
/// test); without it only the sums are, and `false` says they are not finite (see
/// [`corner_into`]).
#[inline(always)]
fn corner_sums<P: Pair, const CHECK_FINITE: bool>(
    lanes: &TripleLanes,
    corner: usize,
    both: &Both,
    centre_m: &Vector3<f64>,
    tolerance_m: f64,
    out: &mut CornerMeasurement,
) -> bool {
    let zero = P::splat(0.0);
    let mut sum = [zero; 3];
    let mut sum_sq = zero;
    let centre = [P::splat(centre_m.x), P::splat(centre_m.y), P::splat(centre_m.z)];
    // The three triples written out, not looped over: each at constant offsets, its bits
    // at constant shifts. Lane l of triple t at bit 2t + l; counted once the corner is done.
    let mut triple = |t: usize| {
        triple_sums::<P, CHECK_FINITE>(
            lanes,
            slot(corner, t),
            both,
            &centre,
            tolerance_m,
            &mut sum,
            &mut sum_sq,
        )
    };
    let (h0, u0) = triple(0);
    let (h1, u1) = triple(1);
    let (h2, u2) = triple(2);
    corner_out(&sum, &sum_sq, h0 | h1 << 2 | h2 << 4, u0 | u1 << 2 | u2 << 4, out)
}

/// A corner's sums and counts into `out`, from the bits of its triples (lane l of triple t
/// at bit 2t + l) that heard and that were used: [`corner_sums`]' end. Returns whether
/// the sums are finite.
#[inline(always)]
fn corner_out<P: Pair>(sum: &[P; 3], sum_sq: &P, heard_bits: u8, used_bits: u8, out: &mut CornerMeasurement) -> bool {
    let finite = P::bits(P::and(P::and(sum[0].finite(), sum[1].finite()), sum[2].finite())) == 0b11;
    let rejected_bits = heard_bits & !used_bits;
    // The set bits among bits 0, 2 and 4 (a table: no popcnt on baseline x86-64).
    const COUNT: [u8; 22] = {
        let mut t = [0; 22];
        let mut i = 0;
        while i < t.len() {
            t[i] = (i as u32 & 0b01_0101).count_ones() as u8;
            i += 1;
        }
        t
    };
    let count = |bits: u8, l: usize| COUNT[usize::from(bits >> l & 0b01_0101)];
    let used = [count(used_bits, 0), count(used_bits, 1)];
    let rejected = [count(rejected_bits, 0), count(rejected_bits, 1)];
    let (sum, sum_sq) = ([sum[0].lanes(), sum[1].lanes(), sum[2].lanes()], sum_sq.lanes());
    let sums = |l: usize| PointSums {
        sum_m: Vector3::new(sum[0][l], sum[1][l], sum[2][l]),
        sum_sq_m2: sum_sq[l],
        used: used[l],
        rejected: rejected[l],
    };
    out.wrist = sums(0);
    out.tool = sums(1);
    finite
}

/// One MU into `out`: [`corner_sums`] without the test of each point, and again with it
/// where the sums are not finite. A sum that took a non-finite point is not finite (no
/// finite addend makes an infinity or a NaN finite again), so finite sums took only finite
/// points, and are what the test of each point keeps.
#[inline(always)]
fn corner_into<P: Pair>(
    lanes: &TripleLanes,
    corner: usize,
    both: &Both,
    centre_m: &Vector3<f64>,
    tolerance_m: f64,
    out: &mut CornerMeasurement,
) {
    if !corner_sums::<P, false>(lanes, corner, both, centre_m, tolerance_m, out) {
        corner_checked::<P>(lanes, corner, both, centre_m, tolerance_m, out);
    }
}

/// [`corner_sums`] testing each point: only for absurd ranges (and, on AVX, for a corner
/// where a triple's spheres miss), so out of line.
#[cold]
#[inline(never)]
fn corner_checked<P: Pair>(
    lanes: &TripleLanes,
    corner: usize,
    both: &Both,
    centre_m: &Vector3<f64>,
    tolerance_m: f64,
    out: &mut CornerMeasurement,
) {
    corner_sums::<P, true>(lanes, corner, both, centre_m, tolerance_m, out);
}

/// One MU: the corner `corner` for both arrays.
pub fn measure_corner(
    geometry: &Geometry,
    corner: usize,
    wrist: &Ranges,
    tool: &Ranges,
    tolerance_m: f64,
) -> CornerMeasurement {
    let mut out = CornerMeasurement::default();
    corner_into::<Native>(
        &geometry.lanes,
        corner % RECEIVERS,
        &Both::of(&geometry.lanes, &Heard::of(wrist), &Heard::of(tool)),
        &geometry.centroid_m,
        tolerance_m,
        &mut out,
    );
    out
}

/// All eight MUs, into `out`, from the wrist and tool arrays' ranges.
pub fn measure_into(
    geometry: &Geometry,
    wrist: &Heard,
    tool: &Heard,
    tolerance_m: f64,
    out: &mut [CornerMeasurement; RECEIVERS],
) {
    both_into(
        geometry,
        &Both::of(&geometry.lanes, wrist, tool),
        tolerance_m,
        true,
        out,
    );
}

/// All eight MUs into `out`: on AVX where `allow_avx` and the CPU has it, else on [`Native`].
fn both_into(
    geometry: &Geometry,
    both: &Both,
    tolerance_m: f64,
    allow_avx: bool,
    out: &mut [CornerMeasurement; RECEIVERS],
) {
    #[cfg(target_arch = "x86_64")]
    if allow_avx && crate::fastmath::avx::available() {
        // SAFETY: the CPU has AVX, just tested.
        unsafe { avx::measure_into(&geometry.lanes, both, &geometry.centroid_m, tolerance_m, out) };
        return;
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = allow_avx;
    for (corner, c) in out.iter_mut().enumerate() {
        corner_into::<Native>(&geometry.lanes, corner, both, &geometry.centroid_m, tolerance_m, c);
    }
}

/// All eight MUs.
pub fn measure(geometry: &Geometry, wrist: &Ranges, tool: &Ranges, tolerance_m: f64) -> [CornerMeasurement; RECEIVERS] {
    let mut out = [CornerMeasurement::default(); RECEIVERS];
    measure_into(geometry, &Heard::of(wrist), &Heard::of(tool), tolerance_m, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::Rig;

    fn exact_ranges(g: &Geometry, p: Vector3<f64>) -> Ranges {
        Ranges(g.positions_m.map(|r| Some((p - r).norm())))
    }

    #[test]
    fn noise_free_ranges_give_every_triple_exact() {
        let g = Rig::default().geometry;
        let mut next = crate::testing::uniform(11);
        for _ in 0..2000 {
            let p = Vector3::new(0.05 + 1.9 * next(), 0.05 + 1.9 * next(), 0.05 + 1.9 * next());
            let ranges = exact_ranges(&g, p);
            for t in g.all_triples() {
                let r = t.receivers.map(|k| ranges.0[k].unwrap());
                match trilaterate(t, r, 0.0) {
                    Trilateration::Point(q) => assert!((q - p).norm() < 1e-9, "{p} → {q}"),
                    other => panic!("{other:?} for {p}"),
                }
            }
        }
    }

    #[test]
    fn a_non_right_angled_triple_is_exact_too() {
        // Measured positions off the perfect box: the general closed form must still be exact.
        let text = "[receivers]\npositions_m = [[0.03,0,0],[2.05,0.02,0],[2,1.97,0.04],[0,2,0],[0,0.02,2.01],[2,0,2],[2,2,2.06],[0,2,1.98]]\n";
        let g = Rig::from_toml_str(text, "t").unwrap().geometry;
        let p = Vector3::new(0.7, 1.2, 0.9);
        let ranges = exact_ranges(&g, p);
        for t in g.all_triples() {
            let r = t.receivers.map(|k| ranges.0[k].unwrap());
            let Trilateration::Point(q) = trilaterate(t, r, 0.0) else {
                panic!()
            };
            assert!((q - p).norm() < 1e-9);
        }
    }

    /// The sums one triple at a time, as a reference: each triple through [`trilaterate`],
    /// added in triple order.
    fn reference(g: &Geometry, wrist: &Ranges, tool: &Ranges, tolerance_m: f64) -> [CornerMeasurement; RECEIVERS] {
        let one = |ranges: &Ranges, triples: &[Triple; 3]| {
            let mut sums = PointSums::default();
            for t in triples {
                let [Some(a), Some(b), Some(c)] = t.receivers.map(|k| ranges.0[k]) else {
                    continue;
                };
                match trilaterate(t, [a, b, c], tolerance_m) {
                    Trilateration::Point(p) => {
                        sums.sum_m += p;
                        sums.sum_sq_m2 += (p - g.centroid_m).norm_squared();
                        sums.used += 1;
                    }
                    Trilateration::Inconsistent { .. } => sums.rejected += 1,
                }
            }
            sums
        };
        std::array::from_fn(|c| CornerMeasurement {
            wrist: one(wrist, &g.triples[c]),
            tool: one(tool, &g.triples[c]),
        })
    }

    fn bits(m: &[CornerMeasurement; RECEIVERS]) -> Vec<(u64, u8, u8)> {
        m.iter()
            .flat_map(|c| [c.wrist, c.tool])
            .flat_map(|s| {
                let mut v: Vec<_> = s.sum_m.iter().map(|x| (x.to_bits(), s.used, s.rejected)).collect();
                v.push((s.sum_sq_m2.to_bits(), s.used, s.rejected));
                v
            })
            .collect()
    }

    /// Ranges about a random point: noisy, some blocked, some far off (an echo), some
    /// absurd (overflow), for the two arrays independently.
    fn awkward_ranges(g: &Geometry, next: &mut impl FnMut() -> f64) -> Ranges {
        let p = Vector3::new(2.2 * next() - 0.1, 2.2 * next() - 0.1, 2.2 * next() - 0.1);
        Ranges(std::array::from_fn(|k| {
            let d = (p - g.positions_m[k]).norm();
            match (next() * 20.0) as u32 {
                0 => None,
                1 => Some(d * 1.5),
                2 => Some(0.0),
                3 => Some(1e200),
                4 => Some(d + 0.004 * (next() - 0.5)),
                _ => Some(d + 0.0005 * (next() - 0.5)),
            }
        }))
    }

    #[test]
    fn lanes_give_each_triple_as_trilaterate_does_to_the_bit() {
        let text = "[receivers]\npositions_m = [[0.03,0,0],[2.05,0.02,0],[2,1.97,0.04],[0,2,0],[0,0.02,2.01],[2,0,2],[2,2,2.06],[0,2,1.98]]\n";
        let rigs = [Rig::default().geometry, Rig::from_toml_str(text, "t").unwrap().geometry];
        let mut next = crate::testing::uniform(5);
        let mut rejected = 0;
        for g in &rigs {
            for _ in 0..3000 {
                let (w, t) = (awkward_ranges(g, &mut next), awkward_ranges(g, &mut next));
                let want = reference(g, &w, &t, 0.005);
                // On AVX where the CPU has it.
                assert_eq!(bits(&measure(g, &w, &t, 0.005)), bits(&want), "{w:?} {t:?}");
                // Without AVX too (the lanes of CPUs that lack it).
                let (w_heard, t_heard) = (Heard::of(&w), Heard::of(&t));
                let both = Both::of(&g.lanes, &w_heard, &t_heard);
                let mut without_avx = [CornerMeasurement::default(); RECEIVERS];
                both_into(g, &both, 0.005, false, &mut without_avx);
                assert_eq!(bits(&without_avx), bits(&want), "{w:?} {t:?}");
                // The portable lanes too (the ones used off x86-64).
                let mut portable = [CornerMeasurement::default(); RECEIVERS];
                for (c, out) in portable.iter_mut().enumerate() {
                    corner_into::<Scalars>(&g.lanes, c, &both, &g.centroid_m, 0.005, out);
                }
                assert_eq!(bits(&portable), bits(&want));
                rejected += want.iter().map(|c| c.wrist.rejected + c.tool.rejected).sum::<u8>() as usize;
            }
        }
        // The awkward cases were reached.
        assert!(rejected > 1000, "{rejected}");
    }

    #[test]
    fn blocked_receivers_drop_their_triples() {
        let g = Rig::default().geometry;
        let p = Vector3::new(0.8, 1.1, 0.6);
        let used = |blocked: &[usize]| {
            let mut r = exact_ranges(&g, p);
            for &k in blocked {
                r.0[k] = None;
            }
            measure(&g, &r, &r, 0.005)
                .iter()
                .map(|c| u32::from(c.wrist.used))
                .sum::<u32>()
        };
        assert_eq!(used(&[]), 24);
        assert_eq!(used(&[0]), 15);
        // Two receivers on one edge: 9 + 9 lost, less the 4 triples that hold both
        // (two at each end of the edge): 14 lost, 10 left.
        assert_eq!(used(&[0, 1]), 10);
        // Figure 19: receivers 3, 6 and 7 shadowed by the arm.
        let left = used(&[2, 5, 6]);
        let by_count = g
            .all_triples()
            .filter(|t| t.receivers.iter().all(|k| ![2, 5, 6].contains(k)))
            .count() as u32;
        assert_eq!(left, by_count);
        assert_eq!(used(&[0, 1, 2, 3, 4, 5, 6, 7]), 0);
    }

    #[test]
    fn disagreeing_ranges_are_rejected_and_small_disagreement_clamped() {
        let g = Rig::default().geometry;
        let t = &g.triples[0][0];
        // A point on the triple's plane (z = 0): radicand 0.
        let p = Vector3::new(0.6, 0.7, 0.0);
        let r = t.receivers.map(|k| (p - g.positions_m[k]).norm());
        let shrink = |by: f64| [r[0] - by, r[1], r[2]];
        assert!(matches!(trilaterate(t, shrink(0.001), 0.005), Trilateration::Point(q) if (q - p).norm() < 0.01));
        assert!(matches!(
            trilaterate(t, shrink(0.05), 0.005),
            Trilateration::Inconsistent { .. }
        ));
    }
}
