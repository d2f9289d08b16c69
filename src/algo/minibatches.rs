//! The minibatches of an update, drawn before it runs: each epoch's shuffle of the samples, cut
//! into equal minibatches (the remainder left out), as rsl_rl draws them. Drawn up front, two
//! updates can run side by side and still take the random numbers they took one after the other.

use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Clone, PartialEq)]
pub struct Minibatches {
    /// Each epoch's order of the sample ids (the previous epoch's order, shuffled again).
    orders: Vec<Vec<usize>>,
    size: usize,
    count: usize,
}

impl Minibatches {
    /// `epochs` shuffles of 0..`samples` from `rng`, each cut into `count` minibatches.
    pub fn draw(samples: usize, epochs: usize, count: usize, rng: &mut ChaCha8Rng) -> Self {
        let mut order: Vec<usize> = (0..samples).collect();
        let orders = (0..epochs)
            .map(|_| {
                order.shuffle(rng);
                order.clone()
            })
            .collect();
        Self {
            orders,
            size: (samples / count.max(1)).max(1),
            count,
        }
    }

    /// Every minibatch's sample ids, epoch after epoch.
    pub fn iter(&self) -> impl Iterator<Item = &[usize]> {
        self.orders
            .iter()
            .flat_map(move |order| order.chunks_exact(self.size).take(self.count))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_draws_are_the_in_place_shuffles_of_each_epoch() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let drawn = Minibatches::draw(10, 2, 3, &mut rng);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut order: Vec<usize> = (0..10).collect();
        let mut expected = Vec::new();
        for _ in 0..2 {
            order.shuffle(&mut rng);
            expected.extend(order.chunks_exact(3).take(3).map(<[usize]>::to_vec));
        }
        let got: Vec<Vec<usize>> = drawn.iter().map(<[usize]>::to_vec).collect();
        assert_eq!(got, expected);
        assert_eq!(got.len(), 6, "3 minibatches of 3 per epoch, one sample left out");
    }
}
