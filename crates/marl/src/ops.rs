//! Fused Leaky-ReLU for the MLP hot path (docs/training.md#local-maddpg): one candle op with its derivative
//! that also appends the constant-one column the next layer's bias is multiplied with.

use candle_core::{CpuStorage, CustomOp1, CustomOp2, Layout, Shape, Tensor};

use crate::mlp::LEAKY_SLOPE;

/// Contiguous f32 view of a CPU tensor's storage.
fn f32_slice<'a>(
    storage: &'a CpuStorage,
    layout: &Layout,
    op: &'static str,
) -> candle_core::Result<&'a [f32]> {
    let (start, end) = layout
        .contiguous_offsets()
        .ok_or_else(|| candle_core::Error::RequiresContiguous { op })?;
    Ok(&storage.as_slice::<f32>()?[start..end])
}

fn rows_cols(layout: &Layout, op: &'static str) -> candle_core::Result<(usize, usize)> {
    match layout.dims() {
        &[rows, cols] => Ok((rows, cols)),
        dims => Err(candle_core::Error::Msg(format!(
            "{op} expects a matrix, got shape {dims:?}"
        ))),
    }
}

/// `[leaky(x), 1]`: rows × n → rows × (n + 1).
struct LeakyReluOnes;

impl CustomOp1 for LeakyReluOnes {
    fn name(&self) -> &'static str {
        "leaky-relu-ones"
    }

    fn cpu_fwd(
        &self,
        storage: &CpuStorage,
        layout: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (rows, cols) = rows_cols(layout, self.name())?;
        let x = f32_slice(storage, layout, self.name())?;
        let mut y = Vec::with_capacity(rows * (cols + 1));
        for row in x.chunks_exact(cols) {
            y.extend(row.iter().map(|&v| v.max(LEAKY_SLOPE * v)));
            y.push(1.0);
        }
        Ok((CpuStorage::F32(y), Shape::from((rows, cols + 1))))
    }

    fn bwd(
        &self,
        arg: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(arg.apply_op2_no_bwd(
            &grad_res.contiguous()?,
            &LeakyReluOnesGrad,
        )?))
    }
}

/// `grad[:, :n] · (1 if x > 0 else slope)`: the derivative of [`LeakyReluOnes`] (the constant
/// column has none) applied to an upstream gradient.
struct LeakyReluOnesGrad;

impl CustomOp2 for LeakyReluOnesGrad {
    fn name(&self) -> &'static str {
        "leaky-relu-ones-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (rows, cols) = rows_cols(l1, self.name())?;
        let x = f32_slice(s1, l1, self.name())?;
        let g = f32_slice(s2, l2, self.name())?;
        let mut dx = Vec::with_capacity(rows * cols);
        for (xr, gr) in x.chunks_exact(cols).zip(g.chunks_exact(cols + 1)) {
            dx.extend(
                xr.iter()
                    .zip(gr)
                    .map(|(&x, &g)| if x > 0.0 { g } else { LEAKY_SLOPE * g }),
            );
        }
        Ok((CpuStorage::F32(dx), l1.shape().clone()))
    }
}

/// Leaky-ReLU with slope [`LEAKY_SLOPE`] followed by a column of ones, differentiable in `x`.
pub fn leaky_relu_ones(x: &Tensor) -> candle_core::Result<Tensor> {
    x.contiguous()?.apply_op1(LeakyReluOnes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    #[test]
    fn leaky_relu_ones_forward_and_gradient_match_the_definition() {
        let x = Var::from_slice(&[-2.0f32, 0.5, 3.0, -0.5], (2, 2), &Device::Cpu).unwrap();
        let y = leaky_relu_ones(x.as_tensor()).unwrap();
        assert_eq!(
            y.to_vec2::<f32>().unwrap(),
            vec![vec![-0.02, 0.5, 1.0], vec![3.0, -0.005, 1.0]]
        );
        let w =
            Tensor::from_slice(&[1.0f32, 2.0, 7.0, 3.0, 4.0, 9.0], (2, 3), &Device::Cpu).unwrap();
        let grads = y.mul(&w).unwrap().sum_all().unwrap().backward().unwrap();
        let dx = grads.get(x.as_tensor()).unwrap().to_vec2::<f32>().unwrap();
        assert_eq!(dx, vec![vec![0.01, 2.0], vec![3.0, 0.04]]);
    }
}
