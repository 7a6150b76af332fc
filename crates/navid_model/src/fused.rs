//! GroupNorm followed by its activation in one pass over the data (a candle `CustomOp1`).
//!
//! The policy's tensors are tiny (a UNet step is a batch of 8 sequences of 8 waypoints), so the
//! separate ops cost more than their arithmetic: candle's GroupNorm is about ten ops and Mish four,
//! each a strided pass that allocates its output. The norm is candle's own arithmetic in its
//! order (the same sums, the same scalar rounding), so with Silu the result equals the composed
//! ops bit for bit; Mish takes one exp instead of three transcendental calls and stays within
//! 1e-6 (relative) of them. Tests check both. Other devices and types take the composed path.

use candle_core::cpu::kernels::VecOps;
use candle_core::{CpuStorage, CustomOp1, DType, Layout, Module, Shape, Tensor};
use candle_nn::{GroupNorm, VarBuilder};

/// The activation after the norm.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    /// x · tanh(softplus(x)) (the diffusion UNet).
    Mish,
    /// x · sigmoid(x) (the compact image encoder).
    Silu,
}

impl Activation {
    #[inline(always)]
    fn apply(self, v: f32) -> f32 {
        match self {
            // tanh(ln(1 + e^v)) = n / (n + 2) with n = e^v (e^v + 2): one exp instead of exp,
            // ln and tanh (which were a third of a planning cycle). Above 20 the factor is 1 in
            // f32, and n would overflow.
            Activation::Mish if v > 20.0 => v,
            Activation::Mish => {
                let e = v.exp();
                let n = e * (e + 2.0);
                v * n / (n + 2.0)
            }
            // candle's Silu.
            Activation::Silu => v / (1.0 + (-v).exp()),
        }
    }

    /// The same through candle's ops.
    pub fn apply_tensor(self, x: &Tensor) -> candle_core::Result<Tensor> {
        match self {
            // softplus overflows to +inf for large x, where tanh gives 1.
            Activation::Mish => x * ((x.exp()? + 1.0)?.log()?.tanh()?),
            Activation::Silu => x.silu(),
        }
    }
}

/// `act(group_norm(x))` for x of shape (B, C, ...).
pub struct GroupNormAct {
    composed: GroupNorm,
    weight: Vec<f32>,
    bias: Vec<f32>,
    groups: usize,
    eps: f64,
    activation: Activation,
}

impl GroupNormAct {
    /// Weights `weight` and `bias` under `vb`, as `candle_nn::group_norm` reads them.
    pub fn new(
        groups: usize,
        channels: usize,
        eps: f64,
        activation: Activation,
        vb: VarBuilder,
    ) -> candle_core::Result<Self> {
        let weight = vb.get_with_hints(channels, "weight", candle_nn::Init::Const(1.))?;
        let bias = vb.get_with_hints(channels, "bias", candle_nn::Init::Const(0.))?;
        Self::from_tensors(groups, weight, bias, eps, activation)
    }

    fn from_tensors(
        groups: usize,
        weight: Tensor,
        bias: Tensor,
        eps: f64,
        activation: Activation,
    ) -> candle_core::Result<Self> {
        let channels = weight.dim(0)?;
        let composed = GroupNorm::new(weight.clone(), bias.clone(), channels, groups, eps)?;
        Ok(GroupNormAct {
            weight: weight.to_dtype(DType::F32)?.to_vec1()?,
            bias: bias.to_dtype(DType::F32)?.to_vec1()?,
            composed,
            groups,
            eps,
            activation,
        })
    }

    /// The same as [`Module::forward`], through candle's separate ops.
    pub fn forward_composed(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        self.activation.apply_tensor(&self.composed.forward(x)?)
    }
}

impl Module for GroupNormAct {
    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        if x.device().is_cpu() && x.dtype() == DType::F32 && x.rank() >= 3 {
            // Strided inputs are made contiguous first, as the composed ops' reshape would.
            x.contiguous()?.apply_op1_no_bwd(self)
        } else {
            self.forward_composed(x)
        }
    }
}

impl CustomOp1 for GroupNormAct {
    fn name(&self) -> &'static str {
        "group-norm-act"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let CpuStorage::F32(data) = storage else { candle_core::bail!("group-norm-act: f32 only") };
        let dims = layout.shape().dims();
        let channels = dims[1];
        if channels != self.weight.len() || !channels.is_multiple_of(self.groups) {
            candle_core::bail!("group-norm-act: {channels} channels for {} weights", self.weight.len());
        }
        let Some((start, end)) = layout.contiguous_offsets() else {
            candle_core::bail!("group-norm-act: the input must be contiguous")
        };
        let src = &data[start..end];
        let inner: usize = dims[2..].iter().product();
        let per_group = channels / self.groups;
        let hidden = per_group * inner;
        // candle divides by a count as an affine `v · (1 / n) + 0` in the element type.
        let inv = (1.0 / hidden as f64) as f32;
        let eps = self.eps as f32;
        let mut out = vec![0f32; src.len()];
        let mut centred = vec![0f32; hidden];
        let mut squares = vec![0f32; hidden];
        for (group_index, (x, y)) in src.chunks_exact(hidden).zip(out.chunks_exact_mut(hidden)).enumerate() {
            let mut sum = 0f32;
            // SAFETY: `x` holds `hidden` elements and `sum` is a valid f32.
            unsafe { f32::vec_reduce_sum(x.as_ptr(), &mut sum, hidden) };
            let mean = sum * inv + 0.0;
            for ((c, s), v) in centred.iter_mut().zip(squares.iter_mut()).zip(x) {
                *c = v - mean;
                *s = *c * *c;
            }
            let mut var = 0f32;
            // SAFETY: as above.
            unsafe { f32::vec_reduce_sum(squares.as_ptr(), &mut var, hidden) };
            let std = ((var * inv + 0.0) * 1.0 + eps).sqrt();
            let first_channel = (group_index % self.groups) * per_group;
            for (i, (c, out)) in centred.iter().zip(y.iter_mut()).enumerate() {
                let ch = first_channel + i / inner;
                *out = self.activation.apply(c / std * self.weight[ch] + self.bias[ch]);
            }
        }
        Ok((CpuStorage::F32(out), layout.shape().clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    fn layer(groups: usize, channels: usize, activation: Activation) -> GroupNormAct {
        // Weights other than 1 and 0, so the affine part is exercised.
        let w: Vec<f32> = (0..channels).map(|i| 0.5 + 0.1 * i as f32).collect();
        let b: Vec<f32> = (0..channels).map(|i| -0.2 + 0.05 * i as f32).collect();
        let t = |v: Vec<f32>| Tensor::from_vec(v, channels, &Device::Cpu).expect("tensor");
        GroupNormAct::from_tensors(groups, t(w), t(b), 1e-5, activation).expect("layer")
    }

    fn input(shape: &[usize]) -> Tensor {
        let n: usize = shape.iter().product();
        // Large and small values of both signs: the activations' tails and their middle.
        let v: Vec<f32> = (0..n).map(|i| ((i * 37 % 101) as f32 - 50.0) * 0.37 + (i % 7) as f32 * 3.1).collect();
        Tensor::from_vec(v, shape, &Device::Cpu).expect("input")
    }

    fn values(t: candle_core::Result<Tensor>) -> Vec<f32> {
        t.and_then(|t| t.flatten_all()).and_then(|t| t.to_vec1()).expect("values")
    }

    const SHAPES: [(usize, [usize; 3]); 3] = [(8, [8, 32, 8]), (4, [3, 16, 35]), (1, [2, 4, 1])];

    #[test]
    fn fused_silu_equals_the_composed_ops_bit_for_bit() {
        for (groups, shape) in SHAPES {
            let layer = layer(groups, shape[1], Activation::Silu);
            let x = input(&shape);
            assert_eq!(values(layer.forward(&x)), values(layer.forward_composed(&x)), "{shape:?}");
        }
    }

    fn assert_close(a: &[f32], b: &[f32]) {
        assert_eq!(a.len(), b.len());
        for (i, (p, q)) in a.iter().zip(b).enumerate() {
            assert!((p - q).abs() <= 1e-6 * q.abs().max(1.0), "element {i}: {p} vs {q}");
        }
    }

    #[test]
    fn fused_mish_matches_the_composed_ops() {
        for (groups, shape) in SHAPES {
            let layer = layer(groups, shape[1], Activation::Mish);
            let x = input(&shape);
            assert_close(&values(layer.forward(&x)), &values(layer.forward_composed(&x)));
        }
    }

    #[test]
    fn mish_in_one_exp_holds_over_the_whole_range() {
        for i in -4000..=4000 {
            let v = i as f32 * 0.025; // -100 ..= 100
            let reference = v as f64 * (v as f64).exp().ln_1p().tanh();
            let got = Activation::Mish.apply(v) as f64;
            assert!((got - reference).abs() <= 1e-6 * reference.abs().max(1.0), "mish({v}) = {got}, not {reference}");
        }
    }

    #[test]
    fn a_strided_input_is_read_in_its_logical_order() {
        let layer = layer(4, 16, Activation::Silu);
        let x = input(&[2, 8, 16]).transpose(1, 2).expect("transpose"); // (2, 16, 8), not contiguous
        assert_eq!(values(layer.forward(&x)), values(layer.forward_composed(&x)));
    }

    #[test]
    fn a_channel_count_that_does_not_match_is_an_error() {
        let layer = layer(4, 16, Activation::Silu);
        assert!(layer.forward(&input(&[1, 8, 4])).is_err());
    }
}
