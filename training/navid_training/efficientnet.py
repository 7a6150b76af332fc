"""EfficientNet-B0 as NoMaD uses it: every BatchNorm replaced by GroupNorm(C/16 groups), the
"static same" padding fixed for a 224-pixel design size (so for any input a stride-2 3x3 pads
(0, 1) and a stride-2 5x5 pads (1, 2)), swish, squeeze-excite of a quarter of the block input.
Parameter names are those of the efficientnet_pytorch checkpoints NoMaD was saved from
(`_conv_stem`, `_bn0`, `_blocks.N._depthwise_conv`, `_conv_head`, ...), so a NoMaD state dict
loads into it; the unused classifier `_fc` is kept for the same reason."""
import torch
from torch import nn
import torch.nn.functional as F

# (repeats, kernel, stride, expand ratio, input filters, output filters) of B0's seven stages.
B0_STAGES = [(1, 3, 1, 1, 32, 16), (2, 3, 2, 6, 16, 24), (2, 5, 2, 6, 24, 40), (3, 3, 2, 6, 40, 80),
             (3, 5, 1, 6, 80, 112), (4, 5, 2, 6, 112, 192), (1, 3, 1, 6, 192, 320)]
FEATURES_PER_GROUP = 16


def norm(c: int) -> nn.GroupNorm:
    return nn.GroupNorm(c // FEATURES_PER_GROUP, c, eps=1e-5)


def same_padding(kernel: int, stride: int) -> tuple[int, int]:
    """(before, after) padding of efficientnet_pytorch's static-same rule for an even size."""
    total = max(kernel - stride, 0) if stride > 1 else kernel - 1
    return total // 2, total - total // 2


class StaticSameConv(nn.Conv2d):
    def __init__(self, inp, out, kernel, stride=1, groups=1, bias=False):
        super().__init__(inp, out, kernel, stride=stride, groups=groups, bias=bias)
        self.pad = same_padding(kernel, stride)

    def forward(self, x):
        a, b = self.pad
        return super().forward(F.pad(x, (a, b, a, b)))


class MBConvBlock(nn.Module):
    def __init__(self, kernel, stride, expand, inp, out, se_ratio=0.25):
        super().__init__()
        mid = inp * expand
        self.expand = expand != 1
        if self.expand:
            self._expand_conv = StaticSameConv(inp, mid, 1)
            self._bn0 = norm(mid)
        self._depthwise_conv = StaticSameConv(mid, mid, kernel, stride, groups=mid)
        self._bn1 = norm(mid)
        squeezed = max(1, int(inp * se_ratio))
        self._se_reduce = nn.Conv2d(mid, squeezed, 1)
        self._se_expand = nn.Conv2d(squeezed, mid, 1)
        self._project_conv = StaticSameConv(mid, out, 1)
        self._bn2 = norm(out)
        self.skip = stride == 1 and inp == out

    def forward(self, x):
        y = F.silu(self._bn0(self._expand_conv(x))) if self.expand else x
        y = F.silu(self._bn1(self._depthwise_conv(y)))
        s = self._se_expand(F.silu(self._se_reduce(y.mean(dim=(2, 3), keepdim=True))))
        y = self._bn2(self._project_conv(torch.sigmoid(s) * y))
        return y + x if self.skip else y


class EfficientNetB0(nn.Module):
    """(B, C, H, W) → (B, 1280): features, global average (NoMaD's extract_features + pooling)."""

    out_features = 1280

    def __init__(self, in_channels: int = 3):
        super().__init__()
        self._conv_stem = StaticSameConv(in_channels, 32, 3, 2)
        self._bn0 = norm(32)
        blocks = []
        for repeats, k, s, e, i, o in B0_STAGES:
            blocks.append(MBConvBlock(k, s, e, i, o))
            blocks += [MBConvBlock(k, 1, e, o, o) for _ in range(repeats - 1)]
        self._blocks = nn.ModuleList(blocks)
        self._conv_head = StaticSameConv(320, 1280, 1)
        self._bn1 = norm(1280)
        self._fc = nn.Linear(1280, 1000)  # unused; present in NoMaD's checkpoints

    def forward(self, x):
        x = F.silu(self._bn0(self._conv_stem(x)))
        for block in self._blocks:
            x = block(x)
        return F.silu(self._bn1(self._conv_head(x))).mean(dim=(2, 3))
