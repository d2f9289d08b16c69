//! PPO's update at a large env count with its minibatches whole and in blocks of at most
//! `Ppo::block_rows` rows, the two alternated in one process so that a shared machine's
//! changing speed falls on both alike (one bench run to the next, this machine's speed moved the
//! loop by more than the blocks' gain).

use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::algo::{OnPolicyAlgorithm, Ppo, Rollout};
use crate::config::Config;
use crate::envs::VecEnv;
use crate::robot_training::RobotTrainError;

/// The median seconds of one update (`ppo.epochs` × `ppo.minibatches` steps) each way.
#[derive(Debug, Clone, Copy)]
pub struct BlocksRow {
    pub envs: usize,
    pub minibatch_rows: usize,
    pub block_rows: usize,
    pub whole_s: f64,
    pub in_blocks_s: f64,
    /// Updates timed each way (after one of each to warm up).
    pub rounds: usize,
}

pub fn ppo_update_in_blocks(base: &Config, envs: usize, rounds: usize) -> Result<BlocksRow, RobotTrainError> {
    let mut config = base.clone();
    config.env.num_envs = 1;
    let trainer = crate::robot_training::robot_trainer(&config)?;
    let device = config
        .train
        .device
        .open()
        .map_err(|e| RobotTrainError::Other(e.to_string()))?;
    let space = trainer.env().action_space();
    let input = trainer.policy_input();
    let steps = config.train.steps_per_env;
    let heads = crate::algo::value_heads(&config, trainer.env().motion_layout())?;
    let rollout = Rollout::made_up(
        steps,
        envs,
        (input.width(), input.width() - input.obs_dims()),
        space,
        heads,
    );
    let mut ppo = Ppo::new(&config.ppo, space);
    let block_rows = ppo.block_rows;
    let minibatches = ppo.draw_minibatches(rollout.len(), &mut ChaCha8Rng::seed_from_u64(config.seed));
    let mut model = trainer.model().clone();
    let (mut whole, mut in_blocks) = (Vec::new(), Vec::new());
    for round in 0..=rounds {
        for (rows, times) in [(usize::MAX, &mut whole), (block_rows, &mut in_blocks)] {
            ppo.block_rows = rows;
            let start = Instant::now();
            model = ppo.update(model, &rollout, &device, &minibatches).0;
            if round > 0 {
                times.push(start.elapsed().as_secs_f64());
            }
        }
    }
    let median = |mut t: Vec<f64>| {
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    Ok(BlocksRow {
        envs,
        minibatch_rows: rollout.len() / config.ppo.minibatches,
        block_rows,
        whole_s: median(whole),
        in_blocks_s: median(in_blocks),
        rounds,
    })
}

pub fn blocks_markdown(row: &BlocksRow) -> String {
    format!(
        "\n## PPO's update in blocks of rows (flex, f32, {} envs: minibatches of {} rows; the median of {} updates each way, alternated)\n\n\
         | minibatch whole (ms) | in blocks of at most {} rows (ms) | in blocks / whole |\n|---:|---:|---:|\n| {:.0} | {:.0} | {:.1}% |\n",
        row.envs,
        row.minibatch_rows,
        row.rounds,
        row.block_rows,
        1e3 * row.whole_s,
        1e3 * row.in_blocks_s,
        100.0 * row.in_blocks_s / row.whole_s
    )
}
