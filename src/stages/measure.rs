//! Stage 1, the Measurement Unit (MU, paper §9.2): one per corner of the box. From the
//! ranges of its four receivers it trilaterates its up to three triples, for both arrays,
//! and sends on only local sums and counts (the paper's local averaging).

use nalgebra::Vector3;

use crate::rig::{Geometry, RECEIVERS, Triple};
use crate::sensor::Ranges;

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

/// One array's ranges as the MUs read them: the value of each valid receiver (0 where
/// blocked) and a bit per valid receiver, so that a triple's test is one mask.
#[derive(Clone, Copy)]
struct Heard {
    range_m: [f64; RECEIVERS],
    valid: u8,
}

impl Heard {
    fn of(ranges: &Ranges) -> Heard {
        let mut h = Heard {
            range_m: [0.0; RECEIVERS],
            valid: 0,
        };
        for (k, r) in ranges.0.iter().enumerate() {
            if let Some(r) = r {
                h.range_m[k] = *r;
                h.valid |= 1 << k;
            }
        }
        h
    }
}

/// The receiver bits of a triple (indices are below [`RECEIVERS`] by construction).
fn triple_mask(t: &Triple) -> u8 {
    t.receivers.iter().fold(0, |m, &k| m | 1u8 << (k % RECEIVERS))
}

fn add_point(sums: &mut PointSums, p: Vector3<f64>, centre_m: &Vector3<f64>) {
    sums.sum_m += p;
    sums.sum_sq_m2 += (p - centre_m).norm_squared();
    sums.used += 1;
}

/// One triple of one array into its corner's sums.
fn add_triple(sums: &mut PointSums, t: &Triple, heard: &Heard, centre_m: &Vector3<f64>, tolerance_m: f64) {
    let r = t.receivers.map(|k| heard.range_m[k % RECEIVERS]);
    match trilaterate(t, r, tolerance_m) {
        Trilateration::Point(p) => add_point(sums, p, centre_m),
        Trilateration::Inconsistent { .. } => sums.rejected += 1,
    }
}

/// The corner's sums for both arrays. Both arrays use the same triples, so where both hear
/// all three receivers the two trilaterations run side by side, lane by lane (the same
/// operations as [`trilaterate`], so the same results), which the compiler can pair.
fn corner_pair(triples: &[Triple; 3], centre_m: &Vector3<f64>, heard: &[Heard; 2], tolerance_m: f64) -> [PointSums; 2] {
    let mut sums = [PointSums::default(); 2];
    for t in triples {
        let m = triple_mask(t);
        let hears = heard.map(|h| h.valid & m == m);
        match hears {
            [true, true] => {}
            [false, false] => continue,
            _ => {
                for a in 0..2 {
                    if hears[a] {
                        add_triple(&mut sums[a], t, &heard[a], centre_m, tolerance_m);
                    }
                }
                continue;
            }
        }
        let [i, j, k] = t.receivers.map(|k| k % RECEIVERS);
        let r1 = [heard[0].range_m[i], heard[1].range_m[i]];
        let r2 = [heard[0].range_m[j], heard[1].range_m[j]];
        let r3 = [heard[0].range_m[k], heard[1].range_m[k]];
        let mut x = [0.0; 2];
        let mut y = [0.0; 2];
        let mut h2 = [0.0; 2];
        for l in 0..2 {
            x[l] = (r1[l] * r1[l] - r2[l] * r2[l] + t.d2_m2) * t.inv_2d_per_m;
            y[l] = (r1[l] * r1[l] - r3[l] * r3[l] + t.ij2_m2 - 2.0 * t.i_m * x[l]) * t.inv_2j_per_m;
            h2[l] = r1[l] * r1[l] - x[l] * x[l] - y[l] * y[l];
        }
        if !(h2[0] >= 0.0 && h2[1] >= 0.0) {
            // A radicand below zero (spheres that barely meet, or miss): the general path.
            for a in 0..2 {
                add_triple(&mut sums[a], t, &heard[a], centre_m, tolerance_m);
            }
            continue;
        }
        let p = [0, 1].map(|l| {
            let h = h2[l].sqrt();
            Vector3::from_fn(|c, _| t.origin_m[c] + t.ex[c] * x[l] + t.ey[c] * y[l] + t.ez[c] * h)
        });
        for (sums, p) in sums.iter_mut().zip(p) {
            if p.iter().all(|c| c.is_finite()) {
                add_point(sums, p, centre_m);
            } else {
                // Only absurd ranges get here (overflow); they are no position.
                sums.rejected += 1;
            }
        }
    }
    sums
}

/// One MU: the corner `corner` for both arrays.
pub fn measure_corner(
    geometry: &Geometry,
    corner: usize,
    wrist: &Ranges,
    tool: &Ranges,
    tolerance_m: f64,
) -> CornerMeasurement {
    let [wrist, tool] = corner_pair(
        &geometry.triples[corner],
        &geometry.centroid_m,
        &[Heard::of(wrist), Heard::of(tool)],
        tolerance_m,
    );
    CornerMeasurement { wrist, tool }
}

/// All eight MUs.
pub fn measure(geometry: &Geometry, wrist: &Ranges, tool: &Ranges, tolerance_m: f64) -> [CornerMeasurement; RECEIVERS] {
    let heard = [Heard::of(wrist), Heard::of(tool)];
    let mut out = [CornerMeasurement::default(); RECEIVERS];
    for (corner, m) in out.iter_mut().enumerate() {
        let [wrist, tool] = corner_pair(&geometry.triples[corner], &geometry.centroid_m, &heard, tolerance_m);
        *m = CornerMeasurement { wrist, tool };
    }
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
        let mut seed = 11u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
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
