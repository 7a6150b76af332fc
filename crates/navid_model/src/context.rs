//! NoMaD's context transformer and distance head: fixed sinusoidal positional encoding, a
//! pre-norm TransformerEncoder (GELU with erf, no final norm) over the observation tokens and the
//! goal token, goal masking by key padding, and the masked average that gives the condition.

use candle_core::{Module, Tensor};
use candle_nn::{layer_norm, linear, ops::softmax_last_dim, LayerNorm, Linear, VarBuilder};

use crate::ModelError;

#[derive(Clone, Debug, PartialEq)]
pub struct ContextConfig {
    pub d_model: usize,
    pub heads: usize,
    pub layers: usize,
    pub ff_dim: usize,
    /// Past frames besides the newest (NoMaD: 3, so 4 observation tokens and a goal token).
    pub context_size: usize,
}

impl ContextConfig {
    pub fn nomad() -> ContextConfig {
        ContextConfig { d_model: 256, heads: 4, layers: 4, ff_dim: 1024, context_size: 3 }
    }

    pub fn tokens(&self) -> usize {
        self.context_size + 2
    }
}

struct EncoderLayer {
    in_proj_w: Tensor,
    in_proj_b: Tensor,
    out_proj: Linear,
    linear1: Linear,
    linear2: Linear,
    norm1: LayerNorm,
    norm2: LayerNorm,
    heads: usize,
}

impl EncoderLayer {
    fn new(c: &ContextConfig, vb: VarBuilder) -> candle_core::Result<EncoderLayer> {
        let d = c.d_model;
        let attn = vb.pp("self_attn");
        Ok(EncoderLayer {
            in_proj_w: attn.get((3 * d, d), "in_proj_weight")?,
            in_proj_b: attn.get(3 * d, "in_proj_bias")?,
            out_proj: linear(d, d, attn.pp("out_proj"))?,
            linear1: linear(d, c.ff_dim, vb.pp("linear1"))?,
            linear2: linear(c.ff_dim, d, vb.pp("linear2"))?,
            norm1: layer_norm(d, 1e-5, vb.pp("norm1"))?,
            norm2: layer_norm(d, 1e-5, vb.pp("norm2"))?,
            heads: c.heads,
        })
    }

    /// x (B, T, D); `key_bias` (B, 1, 1, T): 0 for visible keys, -inf for masked ones.
    fn forward(&self, x: &Tensor, key_bias: &Tensor) -> candle_core::Result<Tensor> {
        let (b, t, d) = x.dims3()?;
        let h = self.heads;
        let dh = d / h;
        let n = self.norm1.forward(x)?;
        let qkv = n.broadcast_matmul(&self.in_proj_w.t()?)?.broadcast_add(&self.in_proj_b)?;
        let split = |i: usize| -> candle_core::Result<Tensor> {
            qkv.narrow(2, i * d, d)?.reshape((b, t, h, dh))?.transpose(1, 2)?.contiguous()
        };
        let (q, k, v) = (split(0)?, split(1)?, split(2)?);
        let scores = (q.matmul(&k.t()?)? / (dh as f64).sqrt())?.broadcast_add(key_bias)?;
        let attn = softmax_last_dim(&scores)?.matmul(&v)?;
        let attn = attn.transpose(1, 2)?.contiguous()?.reshape((b, t, d))?;
        let x = (x + self.out_proj.forward(&attn)?)?;
        let ff = self.linear2.forward(&self.linear1.forward(&self.norm2.forward(&x)?)?.gelu_erf()?)?;
        x + ff
    }
}

pub struct ContextTransformer {
    config: ContextConfig,
    pos_enc: Tensor,
    layers: Vec<EncoderLayer>,
}

impl ContextTransformer {
    /// Weights under `vb` as in NoMaD's `vision_encoder` (`sa_encoder.layers.N...`); the
    /// positional encoding is computed, not read (NoMaD stores it as a buffer).
    pub fn new(config: ContextConfig, vb: VarBuilder) -> Result<ContextTransformer, ModelError> {
        let c = &config;
        if c.heads == 0 || !c.d_model.is_multiple_of(c.heads) || !c.d_model.is_multiple_of(2) {
            return Err(ModelError::Config(format!(
                "context: d_model {} must be even and split into {} heads",
                c.d_model, c.heads
            )));
        }
        let layers = (0..c.layers)
            .map(|i| EncoderLayer::new(c, vb.pp(format!("sa_encoder.layers.{i}"))))
            .collect::<candle_core::Result<Vec<_>>>()?;
        let (n, d) = (c.tokens(), c.d_model);
        let mut pe = vec![0f32; n * d];
        for pos in 0..n {
            for i in (0..d).step_by(2) {
                let div = ((i as f32) * (-(10000f64.ln() / d as f64) as f32)).exp();
                let a = pos as f32 * div;
                pe[pos * d + i] = a.sin();
                pe[pos * d + i + 1] = a.cos();
            }
        }
        Ok(ContextTransformer { pos_enc: Tensor::from_vec(pe, (1, n, d), vb.device())?, layers, config })
    }

    pub fn config(&self) -> &ContextConfig {
        &self.config
    }

    /// The fixed sinusoidal positional encoding (1, tokens, D).
    pub fn positional_encoding(&self) -> &Tensor {
        &self.pos_enc
    }

    /// tokens (B, context+2, D), goal hidden where `goal_masked[b]`; returns the (B, D) condition.
    pub fn forward(&self, tokens: &Tensor, goal_masked: &[bool]) -> Result<Tensor, ModelError> {
        let (b, t, _) = tokens.dims3()?;
        if t != self.config.tokens() || goal_masked.len() != b {
            return Err(ModelError::Config(format!(
                "context: got {t} tokens and {} masks for a batch of {b}; expected {} tokens",
                goal_masked.len(),
                self.config.tokens()
            )));
        }
        let dev = tokens.device();
        let mut bias = vec![0f32; b * t];
        let mut weight = vec![1f32; b * t];
        for (i, &masked) in goal_masked.iter().enumerate() {
            if masked {
                bias[i * t + t - 1] = f32::NEG_INFINITY;
                for j in 0..t {
                    weight[i * t + j] = if j + 1 == t { 0.0 } else { t as f32 / (t - 1) as f32 };
                }
            }
        }
        let key_bias = Tensor::from_vec(bias, (b, 1, 1, t), dev)?;
        let mut x = tokens.broadcast_add(&self.pos_enc)?;
        for layer in &self.layers {
            x = layer.forward(&x, &key_bias)?;
        }
        let w = Tensor::from_vec(weight, (b, t, 1), dev)?;
        Ok(x.broadcast_mul(&w)?.mean(1)?)
    }
}

/// Temporal distance to the goal: Linear D→D/4, ReLU, D/4→D/16, ReLU, D/16→1.
pub struct DistanceHead {
    layers: [Linear; 3],
}

impl DistanceHead {
    /// Weights under `vb` as NoMaD's `dist_pred_net` (`network.0`, `network.2`, `network.4`).
    pub fn new(d: usize, vb: VarBuilder) -> Result<DistanceHead, ModelError> {
        let n = vb.pp("network");
        Ok(DistanceHead {
            layers: [linear(d, d / 4, n.pp("0"))?, linear(d / 4, d / 16, n.pp("2"))?, linear(d / 16, 1, n.pp("4"))?],
        })
    }

    pub fn forward(&self, condition: &Tensor) -> Result<Tensor, ModelError> {
        let x = self.layers[0].forward(condition)?.relu()?;
        let x = self.layers[1].forward(&x)?.relu()?;
        Ok(self.layers[2].forward(&x)?)
    }
}
