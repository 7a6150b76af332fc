//! ConditionalUnet1D (diffusion_policy's layout, FiLM bias-only as NoMaD uses it): predicts the
//! noise in a (B, T, input_dim) action sample given the diffusion step and a global condition.

use candle_core::{DType, Device, Module, Tensor, D};
use candle_nn::{
    conv1d, conv_transpose1d, linear, Conv1d, Conv1dConfig, ConvTranspose1d, ConvTranspose1dConfig, Linear, VarBuilder,
};

use crate::fused::{Activation, GroupNormAct};
use crate::ModelError;

#[derive(Clone, Debug, PartialEq)]
pub struct UnetConfig {
    pub input_dim: usize,
    pub global_cond_dim: usize,
    pub diffusion_step_embed_dim: usize,
    pub down_dims: Vec<usize>,
    pub kernel_size: usize,
    pub n_groups: usize,
}

impl UnetConfig {
    /// NoMaD's noise network: 2-D actions, 256-d condition, down dims 64/128/256, kernel 3.
    pub fn nomad() -> UnetConfig {
        UnetConfig {
            input_dim: 2,
            global_cond_dim: 256,
            diffusion_step_embed_dim: 256,
            down_dims: vec![64, 128, 256],
            kernel_size: 3,
            n_groups: 8,
        }
    }

    fn validate(&self) -> Result<(), ModelError> {
        let bad = |w: String| Err(ModelError::Config(w));
        if self.down_dims.is_empty()
            || self.n_groups == 0
            || self.kernel_size.is_multiple_of(2)
            || self.diffusion_step_embed_dim < 4
        {
            return bad(format!("unet: need down_dims, an odd kernel and a step embedding >= 4 ({self:?})"));
        }
        if self.down_dims.iter().any(|d| !d.is_multiple_of(self.n_groups)) {
            return bad(format!("unet: every down dim must be a multiple of n_groups {}", self.n_groups));
        }
        Ok(())
    }
}

fn mish(x: &Tensor) -> candle_core::Result<Tensor> {
    Activation::Mish.apply_tensor(x)
}

/// A stride-1, same-padded 1-D convolution as one matrix product over every (sample, step) row.
/// candle's conv1d multiplies each sample of the batch separately (a batched product of
/// T-row matrices); folding the batch into the rows makes one product of B·T rows instead.
struct RowConv1d {
    /// (C_in·k, C_out): the (C_out, C_in, k) kernel, flattened and transposed.
    weight_t: Tensor,
    bias: Option<Tensor>,
    kernel: usize,
}

impl RowConv1d {
    fn new(inp: usize, out: usize, kernel: usize, vb: VarBuilder) -> candle_core::Result<Self> {
        let cfg = Conv1dConfig { padding: kernel / 2, ..Default::default() };
        let conv = conv1d(inp, out, kernel, cfg, vb)?;
        Ok(RowConv1d {
            weight_t: conv.weight().reshape((out, inp * kernel))?.t()?.contiguous()?,
            bias: conv.bias().cloned(),
            kernel,
        })
    }

    /// (B, C_in, T) → (B, C_out, T). The row matrix and the output's transposition are plain
    /// loops: candle's strided copies (pad, stack, permute) cost more than the product here.
    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let (b, c, t) = x.dims3()?;
        let k = self.kernel;
        let pad = k / 2;
        let src: Vec<f32> = x.flatten_all()?.to_vec1()?;
        // rows[(b·T + t), c·k + j] = x[b, c, t + j − pad], zero outside.
        let width = c * k;
        let mut rows = vec![0f32; b * t * width];
        for bi in 0..b {
            for ci in 0..c {
                let channel = &src[(bi * c + ci) * t..(bi * c + ci + 1) * t];
                for ti in 0..t {
                    let row = &mut rows[(bi * t + ti) * width + ci * k..][..k];
                    for (j, r) in row.iter_mut().enumerate() {
                        if let Some(&v) = (ti + j).checked_sub(pad).and_then(|s| channel.get(s)) {
                            *r = v;
                        }
                    }
                }
            }
        }
        let rows = Tensor::from_vec(rows, (b * t, width), x.device())?;
        let mut y = rows.matmul(&self.weight_t)?;
        if let Some(bias) = &self.bias {
            y = y.broadcast_add(bias)?;
        }
        let out = y.dim(1)?;
        let flat: Vec<f32> = y.flatten_all()?.to_vec1()?;
        let mut transposed = vec![0f32; flat.len()];
        for bi in 0..b {
            for ti in 0..t {
                for (o, &v) in flat[(bi * t + ti) * out..][..out].iter().enumerate() {
                    transposed[(bi * out + o) * t + ti] = v;
                }
            }
        }
        Tensor::from_vec(transposed, (b, out, t), x.device())
    }
}

struct Conv1dBlock {
    conv: RowConv1d,
    norm_mish: GroupNormAct,
}

impl Conv1dBlock {
    fn new(inp: usize, out: usize, k: usize, groups: usize, vb: VarBuilder) -> candle_core::Result<Self> {
        Ok(Conv1dBlock {
            conv: RowConv1d::new(inp, out, k, vb.pp("block.0"))?,
            norm_mish: GroupNormAct::new(groups, out, 1e-5, Activation::Mish, vb.pp("block.1"))?,
        })
    }

    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        self.norm_mish.forward(&self.conv.forward(x)?)
    }
}

struct ResidualBlock {
    blocks: [Conv1dBlock; 2],
    cond_encoder: Linear,
    residual: Option<RowConv1d>,
}

impl ResidualBlock {
    fn new(inp: usize, out: usize, cond_dim: usize, c: &UnetConfig, vb: VarBuilder) -> candle_core::Result<Self> {
        let (k, g) = (c.kernel_size, c.n_groups);
        Ok(ResidualBlock {
            blocks: [
                Conv1dBlock::new(inp, out, k, g, vb.pp("blocks.0"))?,
                Conv1dBlock::new(out, out, k, g, vb.pp("blocks.1"))?,
            ],
            cond_encoder: linear(cond_dim, out, vb.pp("cond_encoder.1"))?,
            residual: if inp != out { Some(RowConv1d::new(inp, out, 1, vb.pp("residual_conv"))?) } else { None },
        })
    }

    /// `mish_cond`: Mish of the condition, where every block's FiLM encoder starts.
    fn forward(&self, x: &Tensor, mish_cond: &Tensor) -> candle_core::Result<Tensor> {
        let film = self.cond_encoder.forward(mish_cond)?.unsqueeze(D::Minus1)?;
        let h = self.blocks[0].forward(x)?.broadcast_add(&film)?;
        let h = self.blocks[1].forward(&h)?;
        match &self.residual {
            Some(r) => h + r.forward(x)?,
            None => h + x,
        }
    }
}

enum Resample {
    Down(Conv1d),
    Up(ConvTranspose1d),
    Identity,
}

impl Resample {
    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        match self {
            Resample::Down(c) => c.forward(x),
            Resample::Up(c) => c.forward(x),
            Resample::Identity => Ok(x.clone()),
        }
    }
}

pub struct ConditionalUnet1D {
    config: UnetConfig,
    step_linear1: Linear,
    step_linear2: Linear,
    step_freqs: Tensor,
    down: Vec<(ResidualBlock, ResidualBlock, Resample)>,
    mid: Vec<ResidualBlock>,
    up: Vec<(ResidualBlock, ResidualBlock, Resample)>,
    final_block: Conv1dBlock,
    final_conv: RowConv1d,
}

impl ConditionalUnet1D {
    /// Build from weights under `vb` (e.g. `vb.pp("noise_pred_net")` for a NoMaD checkpoint).
    pub fn new(config: UnetConfig, vb: VarBuilder) -> Result<ConditionalUnet1D, ModelError> {
        config.validate()?;
        let c = &config;
        let dsed = c.diffusion_step_embed_dim;
        let cond_dim = dsed + c.global_cond_dim;
        let mut dims = vec![c.input_dim];
        dims.extend(&c.down_dims);
        let in_out: Vec<(usize, usize)> = dims.windows(2).map(|w| (w[0], w[1])).collect();
        let mid_dim = *dims.last().unwrap_or(&c.input_dim);
        let mut down = Vec::new();
        for (i, &(a, b)) in in_out.iter().enumerate() {
            let vb = vb.pp(format!("down_modules.{i}"));
            let last = i + 1 >= in_out.len();
            let resample = if last {
                Resample::Identity
            } else {
                let cfg = Conv1dConfig { padding: 1, stride: 2, ..Default::default() };
                Resample::Down(conv1d(b, b, 3, cfg, vb.pp("2.conv"))?)
            };
            down.push((
                ResidualBlock::new(a, b, cond_dim, c, vb.pp("0"))?,
                ResidualBlock::new(b, b, cond_dim, c, vb.pp("1"))?,
                resample,
            ));
        }
        let mid = (0..2)
            .map(|i| ResidualBlock::new(mid_dim, mid_dim, cond_dim, c, vb.pp(format!("mid_modules.{i}"))))
            .collect::<candle_core::Result<Vec<_>>>()?;
        let mut up = Vec::new();
        for (i, &(a, b)) in in_out[1..].iter().rev().enumerate() {
            let vb = vb.pp(format!("up_modules.{i}"));
            let last = i + 1 >= in_out.len();
            let resample = if last {
                Resample::Identity
            } else {
                let cfg = ConvTranspose1dConfig { padding: 1, stride: 2, ..Default::default() };
                Resample::Up(conv_transpose1d(a, a, 4, cfg, vb.pp("2.conv"))?)
            };
            up.push((
                ResidualBlock::new(b * 2, a, cond_dim, c, vb.pp("0"))?,
                ResidualBlock::new(a, a, cond_dim, c, vb.pp("1"))?,
                resample,
            ));
        }
        let start = c.down_dims[0];
        let half = dsed / 2;
        let scale = (10000f64.ln() / (half as f64 - 1.0)) as f32;
        let freqs: Vec<f32> = (0..half).map(|i| (i as f32 * -scale).exp()).collect();
        Ok(ConditionalUnet1D {
            step_linear1: linear(dsed, dsed * 4, vb.pp("diffusion_step_encoder.1"))?,
            step_linear2: linear(dsed * 4, dsed, vb.pp("diffusion_step_encoder.3"))?,
            step_freqs: Tensor::from_vec(freqs, (1, half), vb.device())?,
            down,
            mid,
            up,
            final_block: Conv1dBlock::new(start, start, c.kernel_size, c.n_groups, vb.pp("final_conv.0"))?,
            final_conv: RowConv1d::new(start, c.input_dim, 1, vb.pp("final_conv.1"))?,
            config,
        })
    }

    pub fn config(&self) -> &UnetConfig {
        &self.config
    }

    /// Noise prediction for `sample` (B, T, input_dim) at diffusion steps `timesteps` (B,) given
    /// `global_cond` (B, global_cond_dim).
    pub fn forward(&self, sample: &Tensor, timesteps: &Tensor, global_cond: &Tensor) -> Result<Tensor, ModelError> {
        let t = timesteps.to_dtype(DType::F32)?.unsqueeze(1)?;
        let emb = t.broadcast_mul(&self.step_freqs)?;
        let emb = Tensor::cat(&[emb.sin()?, emb.cos()?], 1)?;
        let step = self.step_linear2.forward(&mish(&self.step_linear1.forward(&emb)?)?)?;
        // Every residual block's FiLM encoder starts with Mish of the same condition.
        let cond = mish(&Tensor::cat(&[step, global_cond.clone()], 1)?)?;
        let mut x = sample.transpose(1, 2)?.contiguous()?;
        let mut skips = Vec::new();
        for (r1, r2, down) in &self.down {
            x = r2.forward(&r1.forward(&x, &cond)?, &cond)?;
            skips.push(x.clone());
            x = down.forward(&x)?;
        }
        for m in &self.mid {
            x = m.forward(&x, &cond)?;
        }
        for (r1, r2, up) in &self.up {
            let skip = skips.pop().ok_or_else(|| ModelError::Config("unet: skip stack empty".into()))?;
            x = Tensor::cat(&[&x, &skip], 1)?;
            x = r2.forward(&r1.forward(&x, &cond)?, &cond)?;
            x = up.forward(&x)?;
        }
        let x = self.final_conv.forward(&self.final_block.forward(&x)?)?;
        Ok(x.transpose(1, 2)?.contiguous()?)
    }

    /// A CPU device, for callers that do not pick one.
    pub fn cpu() -> Device {
        Device::Cpu
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_nn::VarMap;

    #[test]
    fn row_convolution_equals_candles_conv1d() {
        for (inp, out, kernel, t) in [(2, 32, 3, 8), (32, 64, 5, 4), (64, 16, 1, 2), (3, 5, 3, 1)] {
            let map = VarMap::new();
            let vb = VarBuilder::from_varmap(&map, DType::F32, &Device::Cpu);
            let rows = RowConv1d::new(inp, out, kernel, vb.pp("c")).expect("row conv");
            // The same (randomly initialised) weights through candle's convolution.
            let cfg = Conv1dConfig { padding: kernel / 2, ..Default::default() };
            let reference = conv1d(inp, out, kernel, cfg, vb.pp("c")).expect("conv");
            let n = 3 * inp * t;
            let x: Vec<f32> = (0..n).map(|i| ((i * 29 % 53) as f32 - 26.0) * 0.11).collect();
            let x = Tensor::from_vec(x, (3, inp, t), &Device::Cpu).expect("input");
            let a: Vec<f32> = rows.forward(&x).and_then(|y| y.flatten_all()).and_then(|y| y.to_vec1()).expect("rows");
            let b: Vec<f32> =
                reference.forward(&x).and_then(|y| y.flatten_all()).and_then(|y| y.to_vec1()).expect("reference");
            assert_eq!(a.len(), b.len());
            let worst = a.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(0f32, f32::max);
            assert!(worst <= 1e-5, "{inp}->{out} k{kernel} T{t}: differs by {worst}");
        }
    }
}
