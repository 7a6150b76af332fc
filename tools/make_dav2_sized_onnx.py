#!/usr/bin/env python3
"""A Depth-Anything-V2-Small-sized ONNX graph with random weights, for benchmarks only.

Same shape of work as DAv2 ViT-S at 518x518: a ViT-S/14 encoder (384 wide, 12 blocks, 6 heads,
1369 patch tokens + a class token) and a DPT-style head that reassembles four blocks' tokens,
fuses them coarse to fine and upsamples to a 518x518 relative-disparity map. ~25 M parameters.
Writes model.onnx and depth_model.yaml into OUT (no weights are committed: ~100 MB).

    python3 tools/make_dav2_sized_onnx.py /tmp/dav2_sized
    navid bench perception --model /tmp/dav2_sized --backend onnxruntime
"""
import argparse
from pathlib import Path

import torch
import torch.nn as nn
import torch.nn.functional as F


class Block(nn.Module):
    def __init__(self, dim, heads):
        super().__init__()
        self.n1, self.n2 = nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.heads = heads
        self.qkv, self.proj = nn.Linear(dim, 3 * dim), nn.Linear(dim, dim)
        self.mlp = nn.Sequential(nn.Linear(dim, 4 * dim), nn.GELU(), nn.Linear(4 * dim, dim))

    def forward(self, x):
        n, t, d = x.shape
        q, k, v = self.qkv(self.n1(x)).reshape(n, t, 3, self.heads, d // self.heads).permute(2, 0, 3, 1, 4)
        a = torch.softmax(q @ k.transpose(-1, -2) / (d // self.heads) ** 0.5, dim=-1)
        x = x + self.proj((a @ v).transpose(1, 2).reshape(n, t, d))
        return x + self.mlp(self.n2(x))


class DepthLike(nn.Module):
    def __init__(self, size=518, patch=14, dim=384, depth=12, heads=6, features=64):
        super().__init__()
        self.grid = size // patch
        self.embed = nn.Conv2d(3, dim, patch, patch)
        self.cls = nn.Parameter(torch.zeros(1, 1, dim))
        self.pos = nn.Parameter(torch.randn(1, self.grid * self.grid + 1, dim) * 0.02)
        self.blocks = nn.ModuleList(Block(dim, heads) for _ in range(depth))
        self.taps = (2, 5, 8, 11)
        self.reassemble = nn.ModuleList(nn.Conv2d(dim, features, 1) for _ in self.taps)
        self.fuse = nn.ModuleList(nn.Sequential(nn.Conv2d(features, features, 3, padding=1), nn.ReLU()) for _ in self.taps)
        self.head = nn.Sequential(nn.Conv2d(features, 32, 3, padding=1), nn.ReLU(), nn.Conv2d(32, 1, 1), nn.ReLU())

    def forward(self, image):
        n = image.shape[0]
        x = self.embed(image).flatten(2).transpose(1, 2)
        x = torch.cat([self.cls.expand(n, -1, -1), x], 1) + self.pos
        maps = []
        for i, b in enumerate(self.blocks):
            x = b(x)
            if i in self.taps:
                t = x[:, 1:].transpose(1, 2).reshape(n, -1, self.grid, self.grid)
                maps.append(t)
        # Coarse to fine: scales 1/2, 1, 2, 4 of the patch grid.
        out = None
        for k, (m, r, f) in enumerate(zip(reversed(maps), reversed(list(self.reassemble)), reversed(list(self.fuse)))):
            y = F.interpolate(r(m), scale_factor=2.0 ** (k - 1), mode="bilinear", align_corners=False)
            out = y if out is None else f(F.interpolate(out, size=y.shape[-2:], mode="bilinear", align_corners=False) + y)
        d = self.head(out)
        return F.interpolate(d, size=image.shape[-2:], mode="bilinear", align_corners=False)[:, 0]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path)
    ap.add_argument("--size", type=int, default=518)
    args = ap.parse_args()
    torch.manual_seed(0)
    net = DepthLike(size=args.size).eval()
    params = sum(p.numel() for p in net.parameters())
    args.out.mkdir(parents=True, exist_ok=True)
    with torch.no_grad():
        torch.onnx.export(net, (torch.zeros(1, 3, args.size, args.size),), str(args.out / "model.onnx"),
                          input_names=["image"], output_names=["disparity"], opset_version=17, dynamo=False)
    (args.out / "depth_model.yaml").write_text(
        "name: dav2_sized_random\n"
        f"input: {{name: image, width: {args.size}, height: {args.size}, mean: [0.485, 0.456, 0.406], std: [0.229, 0.224, 0.225]}}\n"
        "output: {name: disparity, kind: relative_disparity, max_depth_m: 20.0}\n")
    print(f"{params / 1e6:.1f} M parameters -> {args.out}")


if __name__ == "__main__":
    main()
