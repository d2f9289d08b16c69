//! The state-space coverage metric (paper Section V-A), and a joint variant of it.
//!
//! Each of the 9 dimensions (v, ω, g) is normalized to [0, 1] by shared bounds, cut into 50
//! uniform bins; a dimension's coverage is the fraction of bins holding at least one sample,
//! and the metric is the mean over the dimensions. Per-dimension marginals can be filled by a
//! handful of skills, so the joint coverage also counts occupied cells of 2-D projections.

/// The 9 dimensions, in o^m order.
pub const DIMENSIONS: [&str; 9] = ["v_x", "v_y", "v_z", "ω_x", "ω_y", "ω_z", "g_x", "g_y", "g_z"];

/// The 2-D projections of the joint coverage: v_x–v_y, v_x–ω_z, g_x–g_y.
pub const JOINT_PAIRS: [(usize, usize); 3] = [(0, 1), (0, 5), (6, 7)];

/// Per-dimension lower and upper bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub lo: [f64; 9],
    pub hi: [f64; 9],
}

impl Bounds {
    /// Min and max of every dimension over all samples of all sets.
    pub fn union<'a>(sets: impl IntoIterator<Item = &'a [[f64; 9]]>) -> Self {
        let mut b = Bounds {
            lo: [f64::INFINITY; 9],
            hi: [f64::NEG_INFINITY; 9],
        };
        for set in sets {
            for s in set {
                for ((lo, hi), x) in b.lo.iter_mut().zip(b.hi.iter_mut()).zip(s) {
                    *lo = lo.min(*x);
                    *hi = hi.max(*x);
                }
            }
        }
        b
    }

    /// ±lin_vel, ±ang_vel, ±1 (projected gravity is a unit vector).
    pub fn fixed(lin_vel: f64, ang_vel: f64) -> Self {
        let half = [lin_vel, lin_vel, lin_vel, ang_vel, ang_vel, ang_vel, 1.0, 1.0, 1.0];
        Bounds {
            lo: half.map(|h| -h),
            hi: half,
        }
    }

    /// x normalized to [0, 1] along dimension d (values outside are clamped).
    pub fn normalize(&self, d: usize, x: f64) -> f64 {
        let span = self.hi[d] - self.lo[d];
        if span <= 0.0 || !span.is_finite() {
            return 0.0;
        }
        ((x - self.lo[d]) / span).clamp(0.0, 1.0)
    }

    fn bin(&self, d: usize, x: f64, bins: usize) -> usize {
        ((self.normalize(d, x) * bins as f64) as usize).min(bins - 1)
    }
}

/// Fraction of the `bins` bins of each dimension holding at least one sample.
pub fn marginal_coverage(samples: &[[f64; 9]], bounds: &Bounds, bins: usize) -> [f64; 9] {
    std::array::from_fn(|d| {
        let mut occupied = vec![false; bins];
        for s in samples {
            occupied[bounds.bin(d, s[d], bins)] = true;
        }
        occupied.iter().filter(|&&o| o).count() as f64 / bins as f64
    })
}

/// The paper's metric: the mean of the 9 marginal coverages.
pub fn coverage(samples: &[[f64; 9]], bounds: &Bounds, bins: usize) -> f64 {
    marginal_coverage(samples, bounds, bins).iter().sum::<f64>() / 9.0
}

/// Fraction of the bins × bins cells of each pair in `JOINT_PAIRS` holding a sample.
pub fn joint_coverage(samples: &[[f64; 9]], bounds: &Bounds, bins: usize) -> [f64; 3] {
    JOINT_PAIRS.map(|(a, b)| {
        let mut occupied = vec![false; bins * bins];
        for s in samples {
            occupied[bounds.bin(a, s[a], bins) * bins + bounds.bin(b, s[b], bins)] = true;
        }
        occupied.iter().filter(|&&o| o).count() as f64 / (bins * bins) as f64
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(values: [f64; 9]) -> [f64; 9] {
        values
    }

    #[test]
    fn marginal_coverage_counts_occupied_bins() {
        // Dimension 0 takes 0, 0.5, 1.0 → bins 0, 5 (of 10) and the last; dimension 1 is
        // constant → one bin; the others span [0, 1] with two samples → two bins.
        let samples = [
            sample([0.0, 7.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            sample([0.5, 7.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]),
            sample([1.0, 7.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]),
        ];
        let bounds = Bounds::union([&samples[..]]);
        let per_dim = marginal_coverage(&samples, &bounds, 10);
        assert_eq!(per_dim[0], 0.3);
        assert_eq!(per_dim[1], 0.1);
        assert_eq!(per_dim[2], 0.2);
        let mean = coverage(&samples, &bounds, 10);
        assert!((mean - (0.3 + 0.1 + 7.0 * 0.2) / 9.0).abs() < 1e-12);
    }

    #[test]
    fn shared_bounds_make_a_narrow_set_score_lower() {
        let wide: Vec<[f64; 9]> = (0..=100).map(|i| [i as f64 / 100.0; 9]).collect();
        let narrow: Vec<[f64; 9]> = (0..=100).map(|i| [i as f64 / 400.0; 9]).collect();
        let shared = Bounds::union([&wide[..], &narrow[..]]);
        assert_eq!(coverage(&wide, &shared, 50), 1.0);
        assert!((coverage(&narrow, &shared, 50) - 13.0 / 50.0).abs() < 1e-12);
        // Alone, each fills its own bins: without shared bounds the table compares nothing.
        assert_eq!(coverage(&narrow, &Bounds::union([&narrow[..]]), 50), 1.0);
    }

    #[test]
    fn joint_coverage_sees_what_marginals_miss() {
        // The diagonal fills every marginal bin but only 10 of 100 joint cells of (v_x, v_y).
        let diagonal: Vec<[f64; 9]> = (0..10).map(|i| [i as f64 + 0.5; 9]).collect();
        let bounds = Bounds {
            lo: [0.0; 9],
            hi: [10.0; 9],
        };
        assert_eq!(marginal_coverage(&diagonal, &bounds, 10)[0], 1.0);
        assert_eq!(joint_coverage(&diagonal, &bounds, 10)[0], 0.1);
        let fixed = Bounds::fixed(3.0, 6.0);
        assert_eq!(fixed.normalize(0, 0.0), 0.5);
        assert_eq!(fixed.normalize(5, 12.0), 1.0, "clamped");
    }
}
