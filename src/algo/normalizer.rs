//! Running mean / std normalization of observations (rsl_rl's empirical normalization).

use serde::{Deserialize, Serialize};

/// Added to the std, as rsl_rl does, so that constant dimensions stay finite.
const STD_EPS: f64 = 1e-2;

/// Per-dimension running mean and variance over every row it has seen (Chan et al.'s
/// parallel update, exact for any batch split).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningNorm {
    mean: Vec<f64>,
    var: Vec<f64>,
    count: f64,
}

impl RunningNorm {
    pub fn new(dims: usize) -> Self {
        Self {
            mean: vec![0.0; dims],
            var: vec![1.0; dims],
            count: 0.0,
        }
    }

    pub fn dims(&self) -> usize {
        self.mean.len()
    }

    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    pub fn std(&self) -> Vec<f64> {
        self.var.iter().map(|v| v.sqrt()).collect()
    }

    /// Adds the rows of `batch` (row-major, `dims` columns; rows of width `stride` ≥ dims whose
    /// first `dims` values are the observation).
    pub fn update(&mut self, batch: &[f32], stride: usize) {
        let d = self.dims();
        let rows = batch.len() / stride;
        if rows == 0 {
            return;
        }
        let n = rows as f64;
        let mut batch_mean = vec![0.0; d];
        for row in batch.chunks(stride) {
            for (m, x) in batch_mean.iter_mut().zip(&row[..d]) {
                *m += *x as f64;
            }
        }
        batch_mean.iter_mut().for_each(|m| *m /= n);
        let mut batch_var = vec![0.0; d];
        for row in batch.chunks(stride) {
            for ((v, m), x) in batch_var.iter_mut().zip(&batch_mean).zip(&row[..d]) {
                *v += (*x as f64 - m).powi(2);
            }
        }
        batch_var.iter_mut().for_each(|v| *v /= n);
        let total = self.count + n;
        for j in 0..d {
            let delta = batch_mean[j] - self.mean[j];
            let m2 = self.var[j] * self.count + batch_var[j] * n + delta * delta * self.count * n / total;
            self.mean[j] += delta * n / total;
            self.var[j] = m2 / total;
        }
        self.count = total;
    }

    /// std + ε: what `Standardizer::apply` divides by.
    pub fn divisor(&self) -> Vec<f64> {
        self.var.iter().map(|v| v.sqrt() + STD_EPS).collect()
    }

    /// The statistics as they are now, with std + ε computed once, for normalizing many rows.
    pub fn standardizer(&self) -> Standardizer<'_> {
        Standardizer {
            mean: &self.mean,
            divisor: self.divisor(),
        }
    }
}

/// (x − mean) / (std + ε) with the running statistics of one moment, the square roots taken
/// once for all the rows it normalizes.
pub struct Standardizer<'a> {
    mean: &'a [f64],
    divisor: Vec<f64>,
}

impl Standardizer<'_> {
    /// The first `dims` values of `x`, normalized into `out`.
    pub fn apply(&self, x: &[f32], out: &mut [f32]) {
        for (((o, &x), m), d) in out.iter_mut().zip(x).zip(self.mean).zip(&self.divisor) {
            *o = ((x as f64 - m) / d) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_stats_equal_the_stats_of_all_rows() {
        let rows: Vec<[f32; 2]> = (0..10).map(|i| [i as f32, 3.0 - 0.5 * (i * i) as f32]).collect();
        let mut norm = RunningNorm::new(2);
        norm.update(&rows[..3].concat(), 2);
        norm.update(&rows[3..].concat(), 2);
        for j in 0..2 {
            let xs: Vec<f64> = rows.iter().map(|r| r[j] as f64).collect();
            let mean = xs.iter().sum::<f64>() / 10.0;
            let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 10.0;
            assert!((norm.mean()[j] - mean).abs() < 1e-9);
            assert!((norm.std()[j] - var.sqrt()).abs() < 1e-9);
        }
        let mut out = [0.0; 2];
        norm.standardizer()
            .apply(&[norm.mean()[0] as f32, norm.mean()[1] as f32], &mut out);
        assert!(out.iter().all(|v| v.abs() < 1e-5));
    }

    /// The divisor taken once per call gives every row the value the per-element formula gives,
    /// to the bit: the trainer's inputs did not change when it was hoisted.
    #[test]
    fn the_standardizer_is_the_per_element_formula() {
        let rows: Vec<f32> = (0..60).map(|i| ((i * 7919) % 101) as f32 * 0.37 - 11.0).collect();
        let mut norm = RunningNorm::new(3);
        norm.update(&rows, 3);
        let standardizer = norm.standardizer();
        for row in rows.chunks(3) {
            let mut out = [0.0f32; 3];
            standardizer.apply(row, &mut out);
            for j in 0..3 {
                let formula = ((row[j] as f64 - norm.mean()[j]) / (norm.std()[j] + STD_EPS)) as f32;
                assert_eq!(out[j].to_bits(), formula.to_bits());
            }
        }
    }

    #[test]
    fn wider_rows_only_read_their_first_dims() {
        let mut norm = RunningNorm::new(1);
        norm.update(&[1.0, 100.0, 3.0, -100.0], 2);
        assert_eq!(norm.mean(), &[2.0]);
    }
}
