//! Clipping of the global gradient norm (PyTorch's clip_grad_norm_), which burn's per-tensor
//! `GradientClippingConfig::Norm` does not do.

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::prelude::*;

struct SquaredNorm<'a> {
    grads: &'a GradientsParams,
    total: Option<Tensor<1>>,
}

impl ModuleVisitor for SquaredNorm<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(param.id) {
            let s = g.square().sum();
            self.total = Some(match self.total.take() {
                Some(t) => t + s,
                None => s,
            });
        }
    }
}

struct Scale<'a> {
    grads: &'a mut GradientsParams,
    factor: f64,
}

impl ModuleVisitor for Scale<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.remove::<D>(param.id) {
            self.grads.register::<D>(param.id, g.mul_scalar(self.factor));
        }
    }
}

struct Add<'a> {
    from: GradientsParams,
    into: &'a mut GradientsParams,
}

impl ModuleVisitor for Add<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.from.remove::<D>(param.id) {
            let sum = match self.into.remove::<D>(param.id) {
                Some(before) => before + g,
                None => g,
            };
            self.into.register::<D>(param.id, sum);
        }
    }
}

/// Adds the gradients of `module`'s parameters in `from` to those in `into`, moving in those that
/// `into` lacks: the gradients of a loss differentiated in parts (one part per set of parameters,
/// or per block of a minibatch's rows).
pub fn add_gradients<M: Module>(module: &M, from: GradientsParams, into: &mut GradientsParams) {
    module.visit(&mut Add { from, into });
}

/// Scales every gradient of `module` by min(1, max_norm / ‖g‖) where ‖g‖ is the norm of all
/// of them together; returns ‖g‖ before clipping.
pub fn clip_global_grad_norm<M: Module>(module: &M, grads: &mut GradientsParams, max_norm: f64) -> f64 {
    let mut norm = SquaredNorm { grads, total: None };
    module.visit(&mut norm);
    let total = norm.total.map_or(0.0, |t| t.into_scalar::<f32>() as f64).sqrt();
    if total > max_norm {
        module.visit(&mut Scale {
            grads,
            factor: max_norm / (total + 1e-6),
        });
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::MlpConfig;

    #[test]
    fn clipping_scales_all_gradients_to_the_max_norm() {
        let device = Device::flex().autodiff();
        device.seed(3);
        let mlp = MlpConfig::new(4, 2).with_hidden(vec![8]).init(&device);
        let x = Tensor::<2>::ones([16, 4], &device).mul_scalar(10.0);
        let loss = mlp.forward(x).square().sum();
        let mut grads = GradientsParams::from_grads(loss.backward(), &mlp);
        let before = clip_global_grad_norm(&mlp, &mut grads, 0.5);
        assert!(before > 0.5);
        let after = clip_global_grad_norm(&mlp, &mut grads, f64::INFINITY);
        assert!((after - 0.5).abs() < 1e-3, "norm after clipping {after}");
    }
}
