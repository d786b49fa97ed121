//! Stage 2, the Averaging Unit (AU, paper §9.2): combines the eight MUs' local sums into
//! the two measured points (eqn 7, over the valid triples only — docs/equations.md §2), their spread,
//! and moves them into the robot base frame (eqn 6 corrected: P_R = P_E − origin).

use nalgebra::Vector3;

use crate::rig::{Geometry, RECEIVERS};
use crate::stages::measure::{CornerMeasurement, PointSums};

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

/// One array's result: how many triples it used and, if any, the point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArrayFix {
    pub triples: u8,
    pub rejected: u8,
    pub fix: Option<Fix>,
}

/// What the AU passes on: Q (wrist array) and P1 (tool array).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Averaged {
    pub wrist: ArrayFix,
    pub tool: ArrayFix,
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
    }
}

/// The AU.
pub fn average(
    geometry: &Geometry,
    base_origin_m: &Vector3<f64>,
    corners: &[CornerMeasurement; RECEIVERS],
) -> Averaged {
    Averaged {
        wrist: combine(geometry, base_origin_m, corners.iter().map(|c| c.wrist)),
        tool: combine(geometry, base_origin_m, corners.iter().map(|c| c.tool)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::Rig;
    use crate::sensor::Ranges;
    use crate::stages::measure::{Trilateration, measure, trilaterate};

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
