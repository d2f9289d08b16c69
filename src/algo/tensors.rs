//! Host buffers to and from burn tensors, and row gathers: what the algorithm and the objectives
//! both move between the CPU-side rollout and the networks.

use burn::prelude::*;

/// Rows asked of memory this many rows before they are copied: a minibatch's rows lie scattered over
/// a rollout larger than the cache (24 MB of policy inputs at 4096 envs), and a copy that waits for
/// each row in turn waits for memory at every row.
const PREFETCH_AHEAD: usize = 16;

/// Rows `ids` of a row-major buffer of width `width`.
pub fn gather_rows(data: &[f32], width: usize, ids: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(ids.len() * width);
    for (n, &i) in ids.iter().enumerate() {
        if let Some(&ahead) = ids.get(n + PREFETCH_AHEAD) {
            prefetch(&data[ahead * width..(ahead + 1) * width]);
        }
        out.extend_from_slice(&data[i * width..(i + 1) * width]);
    }
    out
}

/// Asks the CPU to bring `values` into its cache, without waiting for them: a hint, which changes
/// no value.
#[inline(always)]
fn prefetch(values: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        // One address in each 64-byte line: every 16th value, and the last (a row need not start
        // on a line).
        for value in values.iter().step_by(16).chain(values.last()) {
            // SAFETY: a prefetch reads nothing and faults on no address; this one is in `values`.
            unsafe { _mm_prefetch::<_MM_HINT_T0>((value as *const f32).cast()) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = values;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The rows asked for, in their order, repeated ones too, with rows to prefetch ahead and near
    /// the end of the list, where there are none.
    #[test]
    fn gather_rows_returns_the_rows_asked_for_in_order() {
        let (rows, width) = (50, 7);
        let data: Vec<f32> = (0..rows * width).map(|v| v as f32).collect();
        let ids: Vec<usize> = (0..40).map(|n| (n * 17 + 3) % rows).chain([0, 49, 49]).collect();
        let got = gather_rows(&data, width, &ids);
        let want: Vec<f32> = ids
            .iter()
            .flat_map(|&i| (0..width).map(move |c| (i * width + c) as f32))
            .collect();
        assert_eq!(got, want);
        assert_eq!(gather_rows(&data, width, &[]), Vec::<f32>::new());
    }
}
