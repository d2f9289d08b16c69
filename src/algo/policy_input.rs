//! The policy's input [normalize(o^p), one_hot(k)] (paper Section III-C), or [normalize(o^p), z]
//! for a continuous skill z: built in one place for the trainer, the evaluation and anything else
//! that runs a trained policy.

use super::normalizer::{RunningNorm, Standardizer};

#[derive(Debug, Clone, PartialEq)]
pub struct PolicyInput {
    /// The running mean / std of o^p.
    pub obs_norm: RunningNorm,
    /// Feed normalize(o^p) (`[policy] normalize_observations`); off: o^p as it is.
    pub normalize: bool,
    /// The width of a skill's code: N_k for one_hot(k), or the dimension of z.
    pub skill_width: usize,
}

impl PolicyInput {
    pub fn new(obs_norm: RunningNorm, normalize: bool, skill_width: usize) -> Self {
        Self {
            obs_norm,
            normalize,
            skill_width,
        }
    }

    /// The size of o^p.
    pub fn obs_dims(&self) -> usize {
        self.obs_norm.dims()
    }

    /// The size of one input row: |o^p| + the skill code's width.
    pub fn width(&self) -> usize {
        self.obs_dims() + self.skill_width
    }

    /// [normalize(o^p), code] of one observation and its skill's code into `out` (`width` values),
    /// normalized by `standardizer` when the input is normalized.
    fn write_row(&self, standardizer: Option<&Standardizer>, obs: &[f32], code: &[f32], out: &mut [f32]) {
        let d = self.obs_dims();
        match standardizer {
            Some(s) => s.apply(obs, &mut out[..d]),
            None => out[..d].copy_from_slice(&obs[..d]),
        }
        out[d..].copy_from_slice(code);
    }

    /// The input rows of `picks`, each (row of `obs`, its skill's code), one after the other:
    /// `picks.len()` × `width` values.
    pub fn rows<'c>(&self, obs: &[f32], picks: impl ExactSizeIterator<Item = (usize, &'c [f32])>) -> Vec<f32> {
        let (d, w) = (self.obs_dims(), self.width());
        let standardizer = self.normalize.then(|| self.obs_norm.standardizer());
        let mut out = vec![0.0; picks.len() * w];
        for (row, (i, code)) in out.chunks_mut(w).zip(picks) {
            self.write_row(standardizer.as_ref(), &obs[i * d..(i + 1) * d], code, row);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_normalized_observations_then_the_skill_one_hot() {
        let mut norm = RunningNorm::new(2);
        norm.update(&[0.0, 10.0, 2.0, 30.0], 2); // mean (1, 20), std (1, 10)
        let input = PolicyInput::new(norm, true, 3);
        let obs = [1.0, 20.0, 3.0, 40.0];
        let (k2, k0) = ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        let rows = input.rows(&obs, [(1, &k2[..]), (0, &k0[..])].into_iter());
        let expected = [2.0 / 1.01, 20.0 / 10.01, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0];
        for (got, want) in rows.iter().zip(expected) {
            assert!((got - want).abs() < 1e-5, "{rows:?}");
        }
        let raw = PolicyInput::new(RunningNorm::new(2), false, 3);
        assert_eq!(
            raw.rows(&obs, [(0, &[0.0, 1.0, 0.0][..])].into_iter()),
            vec![1.0, 20.0, 0.0, 1.0, 0.0]
        );
        let continuous = PolicyInput::new(RunningNorm::new(2), false, 2);
        assert_eq!(
            continuous.rows(&obs, [(1, &[0.6, -0.8][..])].into_iter()),
            vec![3.0, 40.0, 0.6, -0.8]
        );
    }
}
