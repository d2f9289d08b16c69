//! Host buffers to and from burn tensors, and row gathers: what the algorithm and the objectives
//! both move between the CPU-side rollout and the networks.

use burn::prelude::*;

/// Rows `ids` of a row-major buffer of width `width`.
pub fn gather_rows(data: &[f32], width: usize, ids: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(ids.len() * width);
    for &i in ids {
        out.extend_from_slice(&data[i * width..(i + 1) * width]);
    }
    out
}

pub fn tensor2(data: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data, [rows, cols]), device)
}

pub fn tensor1(data: Vec<f32>, device: &Device) -> Tensor<1> {
    let n = data.len();
    Tensor::from_data(TensorData::new(data, [n]), device)
}

pub fn to_vec<const D: usize>(x: Tensor<D>) -> Vec<f32> {
    x.into_data()
        .try_into_vec::<f32>()
        .expect("the networks compute in f32")
}

/// Skill indices as an integer tensor.
pub fn skill_tensor(skills: &[usize], device: &Device) -> Tensor<1, Int> {
    let ids: Vec<i64> = skills.iter().map(|&k| k as i64).collect();
    Tensor::from_data(TensorData::new(ids, [skills.len()]), device)
}

/// Finds the first parameter tensor holding a NaN or an infinity.
struct NonFinite {
    found: Option<String>,
}

impl burn::module::ModuleVisitor for NonFinite {
    fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
        if self.found.is_none() {
            let value = param.val();
            let bad = value.clone().is_nan().any().into_scalar() || value.is_inf().any().into_scalar();
            if bad {
                self.found = Some(format!("parameter {:?} of shape {:?}", param.id, param.shape()));
            }
        }
    }
}

/// The first parameter of `module` that holds a NaN or an infinity, described.
pub fn first_non_finite<M: burn::module::Module>(module: &M) -> Option<String> {
    let mut visitor = NonFinite { found: None };
    module.visit(&mut visitor);
    visitor.found
}
