"""The parts of NoMaD's vision encoder after the image encoders: fixed sinusoidal positional
encoding, a pre-norm TransformerEncoder over the observation and goal tokens, goal masking and
the masked average that gives the condition; and the temporal-distance head. Names follow NoMaD
(`positional_encoding.pos_enc`, `sa_encoder.layers.N.self_attn.in_proj_weight`,
`dist_pred_net.network.0.weight`, ...)."""
import math

import torch
from torch import nn


class PositionalEncoding(nn.Module):
    def __init__(self, d_model: int, max_seq_len: int):
        super().__init__()
        pe = torch.zeros(max_seq_len, d_model)
        pos = torch.arange(0, max_seq_len, dtype=torch.float).unsqueeze(1)
        div = torch.exp(torch.arange(0, d_model, 2).float() * (-math.log(10000.0) / d_model))
        pe[:, 0::2] = torch.sin(pos * div)
        pe[:, 1::2] = torch.cos(pos * div)
        self.register_buffer("pos_enc", pe.unsqueeze(0))

    def forward(self, x):
        return x + self.pos_enc[:, : x.size(1), :]


class ContextTransformer(nn.Module):
    """Tokens (B, context+2, D): observations oldest first, then the goal."""

    def __init__(self, d_model: int, context_size: int, heads: int, layers: int, ff_factor: int = 4):
        super().__init__()
        self.context_size = context_size
        self.positional_encoding = PositionalEncoding(d_model, context_size + 2)
        layer = nn.TransformerEncoderLayer(
            d_model, heads, ff_factor * d_model, dropout=0.0, activation="gelu", batch_first=True, norm_first=True
        )
        self.sa_encoder = nn.TransformerEncoder(layer, num_layers=layers, enable_nested_tensor=False)
        n = context_size + 2
        goal_mask = torch.zeros((1, n), dtype=torch.bool)
        goal_mask[:, -1] = True
        self.register_buffer("all_masks", torch.cat([torch.zeros((1, n), dtype=torch.bool), goal_mask]), persistent=False)
        avg = torch.cat([torch.ones((1, n)), (1 - goal_mask.float()) * (n / (n - 1))])
        self.register_buffer("avg_pool_mask", avg, persistent=False)

    def forward(self, tokens, goal_mask):
        """goal_mask (B,) long/bool: 1 hides the goal token. Returns the (B, D) condition."""
        idx = goal_mask.long()
        key_padding = torch.index_select(self.all_masks, 0, idx)
        x = self.sa_encoder(self.positional_encoding(tokens), src_key_padding_mask=key_padding)
        x = x * torch.index_select(self.avg_pool_mask, 0, idx).unsqueeze(-1)
        return x.mean(dim=1)


class DenseNetwork(nn.Module):
    def __init__(self, d: int):
        super().__init__()
        self.network = nn.Sequential(nn.Linear(d, d // 4), nn.ReLU(), nn.Linear(d // 4, d // 16), nn.ReLU(), nn.Linear(d // 16, 1))

    def forward(self, x):
        return self.network(x)
