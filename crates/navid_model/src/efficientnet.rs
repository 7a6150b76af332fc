//! EfficientNet-B0 as NoMaD uses it: GroupNorm (C/16 groups) in place of every BatchNorm,
//! efficientnet_pytorch's "static same" padding fixed for its 224-pixel design size (a stride-2
//! 3x3 pads (0, 1), a stride-2 5x5 pads (1, 2), a stride-1 k x k pads (k-1)/2 both sides),
//! swish, squeeze-excite of a quarter of the block input, 16 MBConv blocks, a 1x1 head to 1280
//! and a global average. Names follow the efficientnet_pytorch checkpoints (`_conv_stem`,
//! `_blocks.N._depthwise_conv`, ...).

use candle_core::{Module, Tensor};
use candle_nn::{conv2d, conv2d_no_bias, group_norm, Conv2d, Conv2dConfig, GroupNorm, VarBuilder};

use crate::ModelError;

/// (repeats, kernel, stride, expand ratio, input filters, output filters) of B0's stages.
const B0_STAGES: [(usize, usize, usize, usize, usize, usize); 7] = [
    (1, 3, 1, 1, 32, 16),
    (2, 3, 2, 6, 16, 24),
    (2, 5, 2, 6, 24, 40),
    (3, 3, 2, 6, 40, 80),
    (3, 5, 1, 6, 80, 112),
    (4, 5, 2, 6, 112, 192),
    (1, 3, 1, 6, 192, 320),
];
const FEATURES_PER_GROUP: usize = 16;
pub const EFFICIENTNET_B0_FEATURES: usize = 1280;

fn norm(channels: usize, vb: VarBuilder) -> Result<GroupNorm, ModelError> {
    Ok(group_norm(channels / FEATURES_PER_GROUP, channels, 1e-5, vb)?)
}

/// (before, after) padding of the static-same rule for an even input size.
fn same_padding(kernel: usize, stride: usize) -> (usize, usize) {
    let total = if stride > 1 { kernel.saturating_sub(stride) } else { kernel - 1 };
    (total / 2, total - total / 2)
}

fn pad2d(x: &Tensor, (before, after): (usize, usize)) -> candle_core::Result<Tensor> {
    if before == 0 && after == 0 {
        return Ok(x.clone());
    }
    x.pad_with_zeros(2, before, after)?.pad_with_zeros(3, before, after)
}

/// A dense convolution with static-same padding and no bias. A 1x1 convolution runs as one
/// matrix product per image over its pixels (candle's convolution would copy the input through
/// im2col).
struct SameConv {
    conv: Conv2d,
    pad: (usize, usize),
    /// (out, in) weights of a 1x1, stride-1 convolution.
    pointwise: Option<Tensor>,
}

impl SameConv {
    fn new(inp: usize, out: usize, kernel: usize, stride: usize, vb: VarBuilder) -> Result<SameConv, ModelError> {
        let cfg = Conv2dConfig { stride, ..Default::default() };
        let conv = conv2d_no_bias(inp, out, kernel, cfg, vb)?;
        let pointwise = (kernel == 1 && stride == 1).then(|| conv.weight().reshape((out, inp))).transpose()?;
        Ok(SameConv { conv, pad: same_padding(kernel, stride), pointwise })
    }

    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        match &self.pointwise {
            Some(w) => {
                // One product per image: candle's batched matmul mishandles a broadcast (stride 0)
                // batch dimension, so the weights are not broadcast.
                let (b, c, h, wd) = x.dims4()?;
                let flat = x.reshape((b, c, h * wd))?;
                let per_image = (0..b).map(|i| w.matmul(&flat.get(i)?)).collect::<candle_core::Result<Vec<_>>>()?;
                Tensor::stack(&per_image, 0)?.reshape((b, w.dim(0)?, h, wd))
            }
            None => self.conv.forward(&pad2d(x, self.pad)?),
        }
    }
}

/// A depthwise convolution as k² shifted, per-channel scaled copies of the input. candle runs a
/// grouped convolution as one convolution per group, which for hundreds of channels is far
/// slower than this.
struct DepthwiseConv {
    /// (C, k*k)
    weight: Tensor,
    kernel: usize,
    stride: usize,
    pad: (usize, usize),
}

impl DepthwiseConv {
    fn new(channels: usize, kernel: usize, stride: usize, vb: VarBuilder) -> Result<DepthwiseConv, ModelError> {
        let weight = vb.get((channels, 1, kernel, kernel), "weight")?.reshape((channels, kernel * kernel))?;
        Ok(DepthwiseConv { weight, kernel, stride, pad: same_padding(kernel, stride) })
    }

    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let (k, s) = (self.kernel, self.stride);
        let x = pad2d(x, self.pad)?;
        let (b, c, hp, wp) = x.dims4()?;
        let (ho, wo) = ((hp - k) / s + 1, (wp - k) / s + 1);
        // Split into s x s phases once; tap (i, j) then reads phase (i % s, j % s) at offset
        // (i / s, j / s), a plain window.
        let (hn, wn) = ((k - 1) / s + ho, (k - 1) / s + wo);
        let x = fit(&fit(&x, 2, s * hn)?, 3, s * wn)?;
        let phased = x.reshape((b, c, hn, s, wn, s))?;
        let mut phases = Vec::with_capacity(s * s);
        for p in 0..s {
            for q in 0..s {
                phases.push(phased.narrow(3, p, 1)?.narrow(5, q, 1)?.reshape((b, c, hn, wn))?);
            }
        }
        let mut acc: Option<Tensor> = None;
        for i in 0..k {
            for j in 0..k {
                let window = phases[(i % s) * s + j % s].narrow(2, i / s, ho)?.narrow(3, j / s, wo)?;
                let w = self.weight.narrow(1, i * k + j, 1)?.reshape((1, c, 1, 1))?;
                let term = window.broadcast_mul(&w)?;
                acc = Some(match acc {
                    Some(a) => (a + term)?,
                    None => term,
                });
            }
        }
        acc.ok_or_else(|| candle_core::Error::Msg("empty kernel".into()))
    }
}

/// Pads with zeros or cuts `dim` to exactly `len`.
fn fit(x: &Tensor, dim: usize, len: usize) -> candle_core::Result<Tensor> {
    let n = x.dim(dim)?;
    if n < len {
        x.pad_with_zeros(dim, 0, len - n)
    } else {
        x.narrow(dim, 0, len)
    }
}

struct MbConvBlock {
    expand: Option<(SameConv, GroupNorm)>,
    depthwise: DepthwiseConv,
    bn1: GroupNorm,
    se_reduce: Conv2d,
    se_expand: Conv2d,
    project: SameConv,
    bn2: GroupNorm,
    skip: bool,
}

impl MbConvBlock {
    fn new(
        (kernel, stride, expand, inp, out): (usize, usize, usize, usize, usize),
        vb: VarBuilder,
    ) -> Result<MbConvBlock, ModelError> {
        let mid = inp * expand;
        let expand = if expand != 1 {
            Some((SameConv::new(inp, mid, 1, 1, vb.pp("_expand_conv"))?, norm(mid, vb.pp("_bn0"))?))
        } else {
            None
        };
        let squeezed = (inp / 4).max(1);
        Ok(MbConvBlock {
            expand,
            depthwise: DepthwiseConv::new(mid, kernel, stride, vb.pp("_depthwise_conv"))?,
            bn1: norm(mid, vb.pp("_bn1"))?,
            se_reduce: conv2d(mid, squeezed, 1, Default::default(), vb.pp("_se_reduce"))?,
            se_expand: conv2d(squeezed, mid, 1, Default::default(), vb.pp("_se_expand"))?,
            project: SameConv::new(mid, out, 1, 1, vb.pp("_project_conv"))?,
            bn2: norm(out, vb.pp("_bn2"))?,
            skip: stride == 1 && inp == out,
        })
    }

    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let y = match &self.expand {
            Some((conv, bn)) => bn.forward(&conv.forward(x)?)?.silu()?,
            None => x.clone(),
        };
        let y = self.bn1.forward(&self.depthwise.forward(&y)?)?.silu()?;
        let squeezed = y.mean_keepdim(3)?.mean_keepdim(2)?;
        let gate = candle_nn::ops::sigmoid(&self.se_expand.forward(&self.se_reduce.forward(&squeezed)?.silu()?)?)?;
        let y = self.bn2.forward(&self.project.forward(&y.broadcast_mul(&gate)?)?)?;
        if self.skip {
            y + x
        } else {
            Ok(y)
        }
    }
}

/// (B, C, H, W) → (B, 1280).
pub struct EfficientNetB0 {
    stem: SameConv,
    bn0: GroupNorm,
    blocks: Vec<MbConvBlock>,
    head: SameConv,
    bn1: GroupNorm,
}

impl EfficientNetB0 {
    pub fn new(in_channels: usize, vb: VarBuilder) -> Result<EfficientNetB0, ModelError> {
        let stem = SameConv::new(in_channels, 32, 3, 2, vb.pp("_conv_stem"))?;
        let bn0 = norm(32, vb.pp("_bn0"))?;
        let mut blocks = Vec::new();
        for (repeats, k, s, e, i, o) in B0_STAGES {
            for r in 0..repeats {
                let (stride, inp) = if r == 0 { (s, i) } else { (1, o) };
                blocks.push(MbConvBlock::new((k, stride, e, inp, o), vb.pp(format!("_blocks.{}", blocks.len())))?);
            }
        }
        Ok(EfficientNetB0 {
            stem,
            bn0,
            blocks,
            head: SameConv::new(320, EFFICIENTNET_B0_FEATURES, 1, 1, vb.pp("_conv_head"))?,
            bn1: norm(EFFICIENTNET_B0_FEATURES, vb.pp("_bn1"))?,
        })
    }

    pub fn forward(&self, x: &Tensor) -> Result<Tensor, ModelError> {
        let mut x = self.bn0.forward(&self.stem.forward(x)?)?.silu()?;
        for block in &self.blocks {
            x = block.forward(&x)?;
        }
        let x = self.bn1.forward(&self.head.forward(&x)?)?.silu()?;
        Ok(x.mean(3)?.mean(2)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn static_same_padding_matches_efficientnet_pytorch_for_even_sizes() {
        assert_eq!(same_padding(3, 2), (0, 1));
        assert_eq!(same_padding(5, 2), (1, 2));
        assert_eq!(same_padding(3, 1), (1, 1));
        assert_eq!(same_padding(5, 1), (2, 2));
        assert_eq!(same_padding(1, 1), (0, 0));
    }

    #[test]
    fn depthwise_matches_a_grouped_convolution() {
        let dev = candle_core::Device::Cpu;
        for (k, s) in [(3, 1), (3, 2), (5, 2), (5, 1)] {
            let x = Tensor::randn(0f32, 1.0, (2, 4, 9, 8), &dev).unwrap();
            let w = Tensor::randn(0f32, 1.0, (4, 1, k, k), &dev).unwrap();
            let vb =
                VarBuilder::from_tensors([("weight".to_string(), w.clone())].into(), candle_core::DType::F32, &dev);
            let ours = DepthwiseConv::new(4, k, s, vb).unwrap().forward(&x).unwrap();
            let pad = same_padding(k, s);
            let reference = pad2d(&x, pad).unwrap().conv2d(&w, 0, s, 1, 4).unwrap();
            assert_eq!(ours.dims(), reference.dims(), "k{k} s{s}");
            let diff = (ours - reference).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap();
            assert!(diff < 1e-5, "k{k} s{s}: {diff}");
        }
    }
}
