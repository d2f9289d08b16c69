//! Statistics over seeds: means with Student's t 95 % confidence intervals, and Welch's interval
//! for the difference of two variants' means.

/// Student's t 0.975 quantile, for 1 … 30 degrees of freedom.
const T_975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120,
    2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
];

/// The 0.975 quantile of Student's t with `df` degrees of freedom (a fractional `df`, from
/// Welch's formula, is rounded down: the wider interval). Beyond the table, the Cornish–Fisher
/// expansion around the normal quantile.
pub fn t_975(df: f64) -> f64 {
    let whole = df.floor().max(1.0) as usize;
    if whole <= T_975.len() {
        return T_975[whole - 1];
    }
    let (z, n): (f64, f64) = (1.959_964, whole as f64);
    z + (z.powi(3) + z) / (4.0 * n) + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * n * n)
}

/// A mean over seeds, with its spread.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeedStats {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (n − 1); 0 for one seed.
    pub std: f64,
    /// Half-width of the 95 % interval of the mean (Student's t); None for one seed.
    pub ci95: Option<f64>,
}

impl SeedStats {
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        if n < 2 {
            return Self {
                n,
                mean,
                std: 0.0,
                ci95: None,
            };
        }
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let std = var.sqrt();
        Self {
            n,
            mean,
            std,
            ci95: Some(t_975((n - 1) as f64) * std / (n as f64).sqrt()),
        }
    }

    /// "mean ± std [low, high] (n = …)" with `decimals`, or "mean (n = 1)".
    pub fn cell(&self, decimals: usize) -> String {
        match self.ci95 {
            None => format!("{:.decimals$} (n = {})", self.mean, self.n),
            Some(h) => format!(
                "{:.decimals$} ± {:.decimals$} [{:.decimals$}, {:.decimals$}] (n = {})",
                self.mean,
                self.std,
                self.mean - h,
                self.mean + h,
                self.n
            ),
        }
    }
}

/// The difference of means a − b with Welch's 95 % interval (unequal variances); None for the
/// interval when either side has a single seed.
pub fn difference(a: &[f64], b: &[f64]) -> (f64, Option<(f64, f64)>) {
    let (sa, sb) = (SeedStats::of(a), SeedStats::of(b));
    let diff = sa.mean - sb.mean;
    if sa.n < 2 || sb.n < 2 {
        return (diff, None);
    }
    let (va, vb) = (sa.std.powi(2) / sa.n as f64, sb.std.powi(2) / sb.n as f64);
    let se = (va + vb).sqrt();
    if se == 0.0 {
        return (diff, Some((diff, diff)));
    }
    let df = (va + vb).powi(2) / (va.powi(2) / (sa.n - 1) as f64 + vb.powi(2) / (sb.n - 1) as f64);
    let h = t_975(df) * se;
    (diff, Some((diff - h, diff + h)))
}

/// The median of `values` (the mean of the middle two for an even count); none when empty.
pub fn median(values: &[f64]) -> Option<f64> {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(sorted[n / 2]),
        _ => Some(0.5 * (sorted[n / 2 - 1] + sorted[n / 2])),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_t_quantiles_match_the_tables_and_approach_the_normal() {
        assert_eq!(t_975(2.0), 4.303);
        assert_eq!(t_975(2.9), 4.303, "fractional df rounds down");
        assert!((t_975(40.0) - 2.021).abs() < 2e-3, "{}", t_975(40.0));
        assert!((t_975(120.0) - 1.980).abs() < 2e-3, "{}", t_975(120.0));
        assert!(t_975(31.0) < t_975(30.0) && t_975(31.0) > 2.03);
    }

    #[test]
    fn a_mean_over_three_seeds_has_the_t_interval() {
        let s = SeedStats::of(&[1.0, 2.0, 3.0]);
        assert_eq!((s.n, s.mean, s.std), (3, 2.0, 1.0));
        let h = s.ci95.unwrap();
        assert!((h - 4.303 / 3f64.sqrt()).abs() < 1e-12);
        assert_eq!(s.cell(1), "2.0 ± 1.0 [-0.5, 4.5] (n = 3)");
        assert_eq!(SeedStats::of(&[7.0]).cell(1), "7.0 (n = 1)");
    }

    #[test]
    fn welch_interval_of_a_difference() {
        // Equal sizes and variances: df = 2(n − 1) = 4, se = sqrt(2/3).
        let (d, ci) = difference(&[4.0, 5.0, 6.0], &[1.0, 2.0, 3.0]);
        let (lo, hi) = ci.unwrap();
        let h = 2.776 * (2.0f64 / 3.0).sqrt();
        assert_eq!(d, 3.0);
        assert!((lo - (3.0 - h)).abs() < 1e-12 && (hi - (3.0 + h)).abs() < 1e-12);
        assert_eq!(difference(&[1.0], &[0.0, 1.0]), (0.5, None));
    }
}
