//! The Gram–Schmidt process across the expert outputs of each sample (paper Eq. 8), in batched
//! tensor ops so that autodiff differentiates through it.

use super::onnx::{Attribute, OnnxGraph};
use burn::prelude::*;

/// Guards every squared norm: a degenerate input (two equal expert outputs) gives a zero
/// vector whose coefficients are 0/ε = 0, with finite gradients.
pub const GRAM_SCHMIDT_EPS: f64 = 1e-6;

/// u: [batch, experts, features] → v of the same shape, with
/// v_i = u_i − Σ_{j<i} (⟨v_j, u_i⟩ / ⟨v_j, v_j⟩) v_j
/// (the paper prints ⟨v_j, v_i⟩ in the denominator, a typo for the projection onto v_j),
/// then, when `normalize`, v_i / ‖v_i‖ (as MOORE does).
pub fn gram_schmidt(u: Tensor<3>, normalize: bool) -> Tensor<3> {
    let [_, experts, _] = u.dims();
    let mut v: Vec<Tensor<3>> = Vec::with_capacity(experts);
    for i in 0..experts {
        let u_i = u.clone().slice(s![.., i..i + 1, ..]);
        let v_i = if i == 0 {
            u_i
        } else {
            let previous = Tensor::cat(v.clone(), 1); // [B, i, F]: v_0 … v_{i−1}
            let dot = (previous.clone() * u_i.clone()).sum_dim(2); // ⟨v_j, u_i⟩: [B, i, 1]
            let norm_sq = previous.clone().square().sum_dim(2).add_scalar(GRAM_SCHMIDT_EPS); // ⟨v_j, v_j⟩
            u_i - (previous * (dot / norm_sq)).sum_dim(1)
        };
        v.push(v_i);
    }
    let v = Tensor::cat(v, 1);
    if normalize {
        let norm = v.clone().square().sum_dim(2).add_scalar(GRAM_SCHMIDT_EPS).sqrt();
        v / norm
    } else {
        v
    }
}

/// `gram_schmidt` as ONNX nodes over the value `u` ([B, E, F], E = `experts`), the loop unrolled.
pub fn gram_schmidt_onnx(g: &mut OnnxGraph, u: &str, experts: usize, normalize: bool) -> String {
    let eps = g.constant("gram_schmidt_eps", &[], &[GRAM_SCHMIDT_EPS as f32]);
    let mut v: Vec<String> = Vec::with_capacity(experts);
    for i in 0..experts as i64 {
        let u_i = g.slice(u, 1, i, i + 1);
        let v_i = if i == 0 {
            u_i
        } else {
            let refs: Vec<&str> = v.iter().map(String::as_str).collect();
            let previous = g.node("Concat", &refs, &[Attribute::Int("axis", 1)]);
            let products = g.node("Mul", &[&previous, &u_i], &[]);
            let dot = g.reduce_sum(&products, &[2]);
            let squares = g.node("Mul", &[&previous, &previous], &[]);
            let squares = g.reduce_sum(&squares, &[2]);
            let norm_sq = g.node("Add", &[&squares, &eps], &[]);
            let coefficient = g.node("Div", &[&dot, &norm_sq], &[]);
            let projections = g.node("Mul", &[&previous, &coefficient], &[]);
            let projection = g.reduce_sum(&projections, &[1]);
            g.node("Sub", &[&u_i, &projection], &[])
        };
        v.push(v_i);
    }
    let refs: Vec<&str> = v.iter().map(String::as_str).collect();
    let v = g.node("Concat", &refs, &[Attribute::Int("axis", 1)]);
    if !normalize {
        return v;
    }
    let squares = g.node("Mul", &[&v, &v], &[]);
    let squares = g.reduce_sum(&squares, &[2]);
    let norm_sq = g.node("Add", &[&squares, &eps], &[]);
    let norm = g.node("Sqrt", &[&norm_sq], &[]);
    g.node("Div", &[&v, &norm], &[])
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    fn values(t: Tensor<3>) -> (Vec<f32>, [usize; 3]) {
        let dims = t.dims();
        (t.into_data().try_into_vec::<f32>().unwrap(), dims)
    }

    fn dot(a: &[f32], b: &[f32]) -> f64 {
        a.iter().zip(b).map(|(x, y)| *x as f64 * *y as f64).sum()
    }

    fn random(device: &Device, dims: [usize; 3], seed: u64) -> Tensor<3> {
        device.seed(seed);
        Tensor::<3>::random(dims, Distribution::Normal(0.0, 1.0), device)
    }

    #[test]
    fn outputs_are_orthogonal_and_span_the_inputs() {
        let device = Device::flex();
        for normalize in [false, true] {
            let u = random(&device, [16, 6, 64], 3);
            let (u_vals, [b, e, f]) = values(u.clone());
            let (v_vals, _) = values(gram_schmidt(u, normalize));
            let row = |vals: &[f32], s: usize, i: usize| vals[(s * e + i) * f..(s * e + i + 1) * f].to_vec();
            for s in 0..b {
                for i in 0..e {
                    let vi = row(&v_vals, s, i);
                    for j in 0..i {
                        let vj = row(&v_vals, s, j);
                        let cos = dot(&vi, &vj) / (dot(&vi, &vi) * dot(&vj, &vj)).sqrt();
                        assert!(cos.abs() < 1e-4, "sample {s}: |cos(v_{i}, v_{j})| = {}", cos.abs());
                    }
                    if normalize {
                        assert!((dot(&vi, &vi) - 1.0).abs() < 1e-4);
                    }
                    // Same span: u_i is its own projection onto v_0 … v_i.
                    let ui = row(&u_vals, s, i);
                    let mut residual: Vec<f64> = ui.iter().map(|&x| x as f64).collect();
                    for j in 0..=i {
                        let vj = row(&v_vals, s, j);
                        let c = dot(&vj, &ui) / dot(&vj, &vj);
                        for (r, x) in residual.iter_mut().zip(&vj) {
                            *r -= c * *x as f64;
                        }
                    }
                    let rel = residual.iter().map(|r| r * r).sum::<f64>().sqrt() / dot(&ui, &ui).sqrt();
                    assert!(rel < 1e-4, "sample {s}: u_{i} leaves span(v_0..v_{i}) by {rel}");
                }
            }
        }
    }

    /// L(u) = Σ w ⊙ GS(u) for a fixed random w.
    fn loss(u: Tensor<3>, w: Tensor<3>, normalize: bool) -> Tensor<1> {
        (gram_schmidt(u, normalize) * w).sum()
    }

    #[test]
    fn gradient_matches_central_finite_differences() {
        let device = Device::flex().autodiff();
        for normalize in [false, true] {
            let dims = [2, 6, 8];
            let u = random(&device, dims, 11).require_grad();
            let w = random(&device, dims, 12);
            let grads = loss(u.clone(), w.clone(), normalize).backward();
            let analytic = u.grad(&grads).unwrap().into_data().try_into_vec::<f32>().unwrap();

            let plain = Device::flex();
            let (u0, _) = values(u.clone().without_autodiff());
            let w = w.without_autodiff();
            let at = |vals: Vec<f32>| {
                let t = Tensor::<3>::from_data(TensorData::new(vals, dims), &plain);
                loss(t, w.clone(), normalize).into_scalar::<f32>() as f64
            };
            let h = 1e-2f32;
            let numeric: Vec<f64> = (0..u0.len())
                .map(|k| {
                    let (mut up, mut down) = (u0.clone(), u0.clone());
                    up[k] += h;
                    down[k] -= h;
                    (at(up) - at(down)) / (2.0 * h as f64)
                })
                .collect();
            let diff: f64 = analytic
                .iter()
                .zip(&numeric)
                .map(|(a, n)| (*a as f64 - n).powi(2))
                .sum::<f64>()
                .sqrt();
            let scale: f64 = numeric.iter().map(|n| n * n).sum::<f64>().sqrt();
            assert!(
                diff / scale < 1e-2,
                "normalize={normalize}: relative gradient error {}",
                diff / scale
            );
        }
    }

    #[test]
    fn a_degenerate_input_gives_finite_values_and_gradients() {
        let device = Device::flex().autodiff();
        for normalize in [false, true] {
            let base = random(&device, [3, 1, 8], 5);
            let other = random(&device, [3, 4, 8], 6);
            // Expert 1 repeats expert 0 exactly; expert 5 is zero.
            let zero = Tensor::<3>::zeros([3, 1, 8], &device);
            let u = Tensor::cat(vec![base.clone(), base, other, zero], 1).require_grad();
            let out = gram_schmidt(u.clone(), normalize);
            let (v, _) = values(out.clone().without_autodiff());
            assert!(v.iter().all(|x| x.is_finite()));
            let grads = out.sum().backward();
            let g = u.grad(&grads).unwrap().into_data().try_into_vec::<f32>().unwrap();
            assert!(
                g.iter().all(|x| x.is_finite()),
                "normalize={normalize}: non-finite gradient"
            );
        }
    }
}
