//! Episode bookkeeping for the log: per-env running sums, and the most recent finished
//! episodes (rsl_rl keeps the last 100).

use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

const RECENT: usize = 100;

/// Running sums of named per-step quantities over each env's current episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeTracker {
    columns: usize,
    running: Vec<f64>,
    lengths: Vec<usize>,
    recent: VecDeque<(Vec<f64>, usize)>,
}

impl EpisodeTracker {
    pub fn new(envs: usize, columns: usize) -> Self {
        Self {
            columns,
            running: vec![0.0; envs * columns],
            lengths: vec![0; envs],
            recent: VecDeque::new(),
        }
    }

    /// Adds one step of env `i`; a finished episode moves to the recent list.
    pub fn add(&mut self, i: usize, values: impl IntoIterator<Item = f64>, done: bool) {
        let row = &mut self.running[i * self.columns..(i + 1) * self.columns];
        for (sum, v) in row.iter_mut().zip(values) {
            *sum += v;
        }
        self.lengths[i] += 1;
        if done {
            if self.recent.len() == RECENT {
                self.recent.pop_front();
            }
            self.recent.push_back((row.to_vec(), self.lengths[i]));
            row.fill(0.0);
            self.lengths[i] = 0;
        }
    }

    /// Mean of each column and of the length over the recent finished episodes, if any.
    pub fn means(&self) -> Option<(Vec<f64>, f64)> {
        if self.recent.is_empty() {
            return None;
        }
        let n = self.recent.len() as f64;
        let mut sums = vec![0.0; self.columns];
        let mut length = 0.0;
        for (row, len) in &self.recent {
            sums.iter_mut().zip(row).for_each(|(s, v)| *s += v);
            length += *len as f64;
        }
        Some((sums.into_iter().map(|s| s / n).collect(), length / n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finished_episodes_are_averaged() {
        let mut t = EpisodeTracker::new(2, 1);
        assert!(t.means().is_none());
        t.add(0, [1.0], false);
        t.add(0, [2.0], true); // episode of env 0: 3 over 2 steps
        t.add(1, [5.0], true); // episode of env 1: 5 over 1 step
        t.add(0, [7.0], false); // running, not counted
        let (means, length) = t.means().unwrap();
        assert_eq!(means, vec![4.0]);
        assert_eq!(length, 1.5);
    }
}
