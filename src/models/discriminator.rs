//! The discriminator set (paper Section III-B): N_d MLPs, the i-th seeing only its slice
//! o^{d_i} of the motion observation and predicting q_i(k | o^{d_i}) over the N_k skills.

use burn::prelude::*;
use burn::tensor::activation;
use rayon::prelude::*;

use super::activation::Activation;
use super::mlp::{Mlp, MlpConfig};
use super::precision::Precision;

#[derive(Config, Debug)]
pub struct DiscriminatorSetConfig {
    /// The o^m columns each discriminator sees (from `DiscriminatorSpec::resolve`).
    pub columns: Vec<Vec<usize>>,
    /// N_k.
    pub n_skills: usize,
    /// Hidden sizes of every discriminator (paper: [256, 256, 128]).
    #[config(default = "vec![256, 256, 128]")]
    pub hidden: Vec<usize>,
    #[config(default = "Activation::Elu")]
    pub activation: Activation,
    #[config(default = "Precision::F32")]
    pub precision: Precision,
}

/// Which columns of o^m a discriminator reads.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Columns {
    /// A contiguous range: a cheap slice.
    Range(usize, usize),
    /// Anything else: a gather.
    List(Vec<usize>),
}

impl Columns {
    fn new(columns: &[usize]) -> Self {
        let contiguous = columns.windows(2).all(|w| w[1] == w[0] + 1);
        match (contiguous, columns.first()) {
            (true, Some(&start)) => Columns::Range(start, start + columns.len()),
            _ => Columns::List(columns.to_vec()),
        }
    }

    fn select(&self, obs: Tensor<2>) -> Tensor<2> {
        match self {
            Columns::Range(start, end) => obs.slice(s![.., *start..*end]),
            Columns::List(list) => {
                let ids: Vec<i64> = list.iter().map(|&c| c as i64).collect();
                let ids = Tensor::<1, Int>::from_data(TensorData::new(ids, [list.len()]), &obs.device());
                obs.select(1, ids)
            }
        }
    }
}

#[derive(Module, Debug)]
pub struct Discriminator {
    net: Mlp,
    #[module(skip)]
    columns: Columns,
}

#[derive(Module, Debug)]
pub struct DiscriminatorSet {
    members: Vec<Discriminator>,
}

/// One discriminator's verdict on a batch.
pub struct Verdict {
    /// Unnormalized scores over the skills: [B, N_k].
    pub logits: Tensor<2>,
    /// log q_i(k | o^{d_i}) of each sample's own skill: [B].
    pub log_q: Tensor<1>,
}

impl Verdict {
    /// Fraction of samples whose most likely skill is their own.
    pub fn accuracy(&self, skills: &Tensor<1, Int>) -> f32 {
        (self.correct(skills) as f64 / self.logits.dims()[0] as f64) as f32
    }

    /// Number of samples whose most likely skill is their own.
    pub fn correct(&self, skills: &Tensor<1, Int>) -> usize {
        let [batch, _] = self.logits.dims();
        let predicted = self.logits.clone().argmax(1).reshape([batch]);
        predicted.equal(skills.clone()).int().sum().into_scalar::<i64>() as usize
    }
}

impl DiscriminatorSetConfig {
    pub fn init(&self, device: &Device) -> DiscriminatorSet {
        let members = self
            .columns
            .iter()
            .map(|cols| Discriminator {
                net: MlpConfig::new(cols.len(), self.n_skills)
                    .with_hidden(self.hidden.clone())
                    .with_activation(self.activation)
                    .with_precision(self.precision)
                    .init(device),
                columns: Columns::new(cols),
            })
            .collect();
        DiscriminatorSet { members }
    }
}

impl DiscriminatorSet {
    pub fn len(&self) -> usize {
        self.members.len()
    }

    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// Every discriminator's logits and log q_i(k | o^{d_i}) for o^m [B, 33] and skills [B]; the
    /// members side by side (their column selections and log-softmaxes run on one thread each).
    pub fn judge(&self, obs_motion: Tensor<2>, skills: &Tensor<1, Int>) -> Vec<Verdict> {
        let [batch, _] = obs_motion.dims();
        let own_skill = skills.clone().reshape([batch, 1]);
        self.members
            .par_iter()
            .map(|d| {
                let logits = d.net.forward(d.columns.select(obs_motion.clone()));
                let log_q = activation::log_softmax(logits.clone(), 1)
                    .gather(1, own_skill.clone())
                    .reshape([batch]);
                Verdict { logits, log_q }
            })
            .collect()
    }

    /// The training loss: Σ_i of each discriminator's cross-entropy −mean log q_i(k | o^{d_i}).
    /// The members share no parameter, so one backward pass trains each on its own loss.
    pub fn cross_entropy(verdicts: &[Verdict]) -> Tensor<1> {
        verdicts
            .iter()
            .map(|v| v.log_q.clone().mean().neg())
            .reduce(|a, b| a + b)
            .expect("at least one discriminator")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::ObsLayout;
    use crate::models::DiscriminatorSpec;
    use burn::optim::{AdamConfig, GradientsParams};
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;

    fn md_config(n_skills: usize) -> DiscriminatorSetConfig {
        let columns = DiscriminatorSpec::preset("md")
            .unwrap()
            .resolve(&ObsLayout::a1_motion())
            .unwrap();
        DiscriminatorSetConfig::new(columns, n_skills)
    }

    /// 4 skills, each a distinct random centre in R^33 plus unit noise: separable in every slice.
    fn dataset(n: usize, n_skills: usize, seed: u64) -> (Vec<f32>, Vec<i64>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let centres: Vec<Vec<f32>> = (0..n_skills)
            .map(|_| (0..33).map(|_| 3.0 * rng.sample::<f32, _>(StandardNormal)).collect())
            .collect();
        let mut obs = Vec::with_capacity(n * 33);
        let mut skills = Vec::with_capacity(n);
        for i in 0..n {
            let k = i % n_skills;
            skills.push(k as i64);
            obs.extend(centres[k].iter().map(|c| c + rng.sample::<f32, _>(StandardNormal)));
        }
        (obs, skills)
    }

    #[test]
    fn each_discriminator_reaches_95_percent_on_separable_data() {
        let device = Device::flex().autodiff();
        device.seed(1);
        let mut set = md_config(4).init(&device);
        let mut optim = AdamConfig::new().with_epsilon(1e-8).init();
        let (obs, skills) = dataset(512, 4, 2);
        let obs = Tensor::<2>::from_data(TensorData::new(obs, [512, 33]), &device);
        let skills = Tensor::<1, Int>::from_data(TensorData::new(skills, [512]), &device);
        for _ in 0..200 {
            let loss = DiscriminatorSet::cross_entropy(&set.judge(obs.clone(), &skills));
            let grads = GradientsParams::from_grads(loss.backward(), &set);
            set = optim.step(1e-3, set, grads);
        }
        let (test_obs, test_skills) = dataset(256, 4, 2);
        let plain = Device::flex();
        let test_obs = Tensor::<2>::from_data(TensorData::new(test_obs, [256, 33]), &plain);
        let test_skills = Tensor::<1, Int>::from_data(TensorData::new(test_skills, [256]), &plain);
        for (i, verdict) in set.valid().judge(test_obs, &test_skills).iter().enumerate() {
            let acc = verdict.accuracy(&test_skills);
            assert!(acc > 0.95, "discriminator {i}: accuracy {acc}");
        }
    }

    #[test]
    fn each_discriminator_sees_exactly_its_slice() {
        let device = Device::flex();
        device.seed(4);
        let columns = vec![vec![0, 1, 2, 3, 4, 5], vec![6, 7, 8], vec![9, 30, 32]]; // the last one gathers
        let set = DiscriminatorSetConfig::new(columns.clone(), 5).init(&device);
        let (obs, skills) = dataset(8, 5, 7);
        let skills = Tensor::<1, Int>::from_data(TensorData::new(skills, [8]), &device);
        let logits = |obs: &Vec<f32>| -> Vec<Vec<f32>> {
            let t = Tensor::<2>::from_data(TensorData::new(obs.clone(), [8, 33]), &device);
            set.judge(t, &skills)
                .into_iter()
                .map(|v| v.logits.into_data().try_into_vec::<f32>().unwrap())
                .collect()
        };
        let base = logits(&obs);
        for column in 0..33 {
            let mut perturbed = obs.clone();
            for row in 0..8 {
                perturbed[row * 33 + column] += 1.0;
            }
            let after = logits(&perturbed);
            for (i, cols) in columns.iter().enumerate() {
                let changed = base[i].iter().zip(&after[i]).any(|(a, b)| (a - b).abs() > 1e-6);
                assert_eq!(changed, cols.contains(&column), "discriminator {i}, column {column}");
            }
        }
    }
}
