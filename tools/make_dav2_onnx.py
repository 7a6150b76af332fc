#!/usr/bin/env python3
"""Depth Anything V2 as an ONNX depth model for depth_node: the real architecture, exported at the
input size depth_node will feed it, with the depth_model.yaml that says so.

The network is Depth Anything V2's (Yang et al. 2024): a DINOv2 ViT/14 encoder (class token,
learned position embedding interpolated bicubically to the input's patch grid, LayerScale blocks,
the final norm on four intermediate layers) and the DPT head (per-layer projection and resizing,
RefineNet fusion with residual conv units, the output convolutions, ReLU). Parameter names are
the published checkpoint's, so `--checkpoint` loads it as it is:

    # the published Small model (download depth_anything_v2_vits.pth on a machine that can):
    python3 tools/make_dav2_onnx.py models/dav2_small --encoder vits \\
        --checkpoint depth_anything_v2_vits.pth --camera 160x120 --size 266
    ros2 run navid_depth_node depth_node --ros-args -p model:=models/dav2_small

    # the same architecture with random weights (speed measurements):
    python3 tools/make_dav2_onnx.py /tmp/dav2_vits --encoder vits --camera 160x120 --size 518

    # a reduced one (narrow and shallow, same structure): the committed test fixture
    python3 tools/make_dav2_onnx.py crates/navid_depth/tests/fixtures/dav2_reduced --encoder reduced \\
        --camera 160x120 --size 70 --reference

The graph is exported at the input size depth_node computes from the camera size, `--size` and
the multiple of 14 (navid_depth::config::DepthModelConfig::input_size, Depth Anything's "lower
bound" rule), so the position embedding is interpolated once, at export. `--reference` also
writes the network's output on a fixed image (reference_disparity.f32, at the camera size) after
depth_node's preprocessing (Pillow's bilinear resize, ImageNet mean and std), for the tests.
"""
import argparse
import math
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from PIL import Image

ENCODERS = {
    # embed_dim, depth, heads, DPT features, DPT out_channels, intermediate layers
    "vits": (384, 12, 6, 64, [48, 96, 192, 384], [2, 5, 8, 11]),
    "vitb": (768, 12, 12, 128, [96, 192, 384, 768], [2, 5, 8, 11]),
    "vitl": (1024, 24, 16, 256, [256, 512, 1024, 1024], [4, 11, 17, 23]),
    "reduced": (32, 4, 2, 8, [4, 8, 16, 32], [0, 1, 2, 3]),
}
PATCH = 14
TRAIN_GRID = 37  # DINOv2's 518 px position embedding: 37 x 37 patches


class PatchEmbed(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.proj = nn.Conv2d(3, dim, PATCH, PATCH)

    def forward(self, x):
        return self.proj(x).flatten(2).transpose(1, 2)


class Attention(nn.Module):
    def __init__(self, dim, heads):
        super().__init__()
        self.heads = heads
        self.qkv, self.proj = nn.Linear(dim, 3 * dim), nn.Linear(dim, dim)

    def forward(self, x):
        n, t, d = x.shape
        q, k, v = self.qkv(x).reshape(n, t, 3, self.heads, d // self.heads).permute(2, 0, 3, 1, 4)
        a = torch.softmax((q * (d // self.heads) ** -0.5) @ k.transpose(-2, -1), dim=-1)
        return self.proj((a @ v).transpose(1, 2).reshape(n, t, d))


class Mlp(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.fc1, self.act, self.fc2 = nn.Linear(dim, 4 * dim), nn.GELU(), nn.Linear(4 * dim, dim)

    def forward(self, x):
        return self.fc2(self.act(self.fc1(x)))


class LayerScale(nn.Module):
    def __init__(self, dim):
        super().__init__()
        # DINOv2 trains from 1e-5; random weights start at 1 so the encoder shapes the output.
        self.gamma = nn.Parameter(torch.ones(dim))

    def forward(self, x):
        return x * self.gamma


class Block(nn.Module):
    def __init__(self, dim, heads):
        super().__init__()
        self.norm1, self.attn, self.ls1 = nn.LayerNorm(dim, eps=1e-6), Attention(dim, heads), LayerScale(dim)
        self.norm2, self.mlp, self.ls2 = nn.LayerNorm(dim, eps=1e-6), Mlp(dim), LayerScale(dim)

    def forward(self, x):
        x = x + self.ls1(self.attn(self.norm1(x)))
        return x + self.ls2(self.mlp(self.norm2(x)))


class DinoVisionTransformer(nn.Module):
    def __init__(self, dim, depth, heads):
        super().__init__()
        self.patch_embed = PatchEmbed(dim)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, dim))
        self.pos_embed = nn.Parameter(torch.randn(1, TRAIN_GRID * TRAIN_GRID + 1, dim) * 0.02)
        self.mask_token = nn.Parameter(torch.zeros(1, dim))
        self.blocks = nn.ModuleList(Block(dim, heads) for _ in range(depth))
        self.norm = nn.LayerNorm(dim, eps=1e-6)

    def interpolate_pos_encoding(self, gh, gw):
        cls, grid = self.pos_embed[:, :1], self.pos_embed[:, 1:]
        d = grid.shape[-1]
        grid = grid.reshape(1, TRAIN_GRID, TRAIN_GRID, d).permute(0, 3, 1, 2)
        # DINOv2's offset keeps the interpolated grid from being one patch short.
        scale = ((gh + 0.1) / TRAIN_GRID, (gw + 0.1) / TRAIN_GRID)
        grid = F.interpolate(grid, scale_factor=scale, mode="bicubic", antialias=False)
        return torch.cat([cls, grid.permute(0, 2, 3, 1).reshape(1, gh * gw, d)], 1)

    def get_intermediate_layers(self, x, layers):
        n, (h, w) = x.shape[0], (int(v) for v in x.shape[-2:])
        gh, gw = h // PATCH, w // PATCH
        t = self.patch_embed(x)
        t = torch.cat([self.cls_token.expand(n, -1, -1), t], 1) + self.interpolate_pos_encoding(gh, gw)
        out = []
        for i, block in enumerate(self.blocks):
            t = block(t)
            if i in layers:
                out.append(self.norm(t)[:, 1:])
        return out


class ResidualConvUnit(nn.Module):
    def __init__(self, features):
        super().__init__()
        self.conv1 = nn.Conv2d(features, features, 3, padding=1)
        self.conv2 = nn.Conv2d(features, features, 3, padding=1)
        self.activation = nn.ReLU(False)

    def forward(self, x):
        return self.conv2(self.activation(self.conv1(self.activation(x)))) + x


class FeatureFusionBlock(nn.Module):
    def __init__(self, features):
        super().__init__()
        self.out_conv = nn.Conv2d(features, features, 1)
        self.resConfUnit1, self.resConfUnit2 = ResidualConvUnit(features), ResidualConvUnit(features)

    def forward(self, x, skip=None, size=None):
        if skip is not None:
            x = x + self.resConfUnit1(skip)
        x = self.resConfUnit2(x)
        if size is None:
            x = F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=True)
        else:
            x = F.interpolate(x, size=size, mode="bilinear", align_corners=True)
        return self.out_conv(x)


class Scratch(nn.Module):
    def __init__(self, out_channels, features):
        super().__init__()
        for k, c in enumerate(out_channels, 1):
            setattr(self, f"layer{k}_rn", nn.Conv2d(c, features, 3, padding=1, bias=False))
        for k in range(1, 5):
            setattr(self, f"refinenet{k}", FeatureFusionBlock(features))
        self.output_conv1 = nn.Conv2d(features, features // 2, 3, padding=1)
        self.output_conv2 = nn.Sequential(
            nn.Conv2d(features // 2, 32, 3, padding=1), nn.ReLU(True), nn.Conv2d(32, 1, 1), nn.ReLU(True), nn.Identity()
        )


class DPTHead(nn.Module):
    def __init__(self, dim, features, out_channels):
        super().__init__()
        self.projects = nn.ModuleList(nn.Conv2d(dim, c, 1) for c in out_channels)
        self.resize_layers = nn.ModuleList([
            nn.ConvTranspose2d(out_channels[0], out_channels[0], 4, stride=4),
            nn.ConvTranspose2d(out_channels[1], out_channels[1], 2, stride=2),
            nn.Identity(),
            nn.Conv2d(out_channels[3], out_channels[3], 3, stride=2, padding=1),
        ])
        self.scratch = Scratch(out_channels, features)

    def forward(self, tokens, gh, gw):
        layers = []
        for t, project, resize in zip(tokens, self.projects, self.resize_layers):
            x = t.permute(0, 2, 1).reshape(t.shape[0], t.shape[-1], gh, gw)
            layers.append(resize(project(x)))
        s = self.scratch
        l1, l2, l3, l4 = (getattr(s, f"layer{k}_rn")(x) for k, x in enumerate(layers, 1))
        size = lambda t: tuple(int(v) for v in t.shape[2:])  # noqa: E731
        p4 = s.refinenet4(l4, size=size(l3))
        p3 = s.refinenet3(p4, l3, size=size(l2))
        p2 = s.refinenet2(p3, l2, size=size(l1))
        p1 = s.refinenet1(p2, l1)
        out = F.interpolate(s.output_conv1(p1), (gh * PATCH, gw * PATCH), mode="bilinear", align_corners=True)
        return s.output_conv2(out)


class DepthAnythingV2(nn.Module):
    def __init__(self, encoder):
        super().__init__()
        dim, depth, heads, features, out_channels, self.layers = ENCODERS[encoder]
        self.pretrained = DinoVisionTransformer(dim, depth, heads)
        self.depth_head = DPTHead(dim, features, out_channels)

    def forward(self, image):
        # The graph is exported for one input size: its shapes are constants.
        gh, gw = int(image.shape[-2]) // PATCH, int(image.shape[-1]) // PATCH
        tokens = self.pretrained.get_intermediate_layers(image, self.layers)
        return F.relu(self.depth_head(tokens, gh, gw)).squeeze(1)


def input_size(width, height, size, multiple=PATCH):
    """navid_depth::config::DepthModelConfig::input_size: the short side at least `size`."""
    scale = max(size / width, size / height)

    def fit(x):
        y = round(x * scale / multiple) * multiple
        return int(max(math.ceil(x * scale / multiple) * multiple if y < size else y, multiple))

    return fit(width), fit(height)


def formula_image(width, height):
    """crates/navid_depth/tests/common's formula image (packed RGB8)."""
    y, x = np.mgrid[0:height, 0:width]
    return np.stack([(x * 7 + y * 3) % 256, (x * 2 + y * 5 + 40) % 256, ((x // 8 + y // 8) % 2) * 160 + 40], -1).astype(np.uint8)


MEAN, STD = [0.485, 0.456, 0.406], [0.229, 0.224, 0.225]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path)
    ap.add_argument("--encoder", choices=sorted(ENCODERS), default="vits")
    ap.add_argument("--checkpoint", type=Path, help="a published depth_anything_v2_*.pth (default: random weights)")
    ap.add_argument("--camera", default="160x120", help="the camera image size WxH depth_node will get")
    ap.add_argument("--size", type=int, default=518, help="the short side of the network input (a multiple of 14 is best)")
    ap.add_argument("--max-depth", type=float, default=20.0)
    ap.add_argument("--reference", action="store_true", help="also write the output on the formula image")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    cw, ch = (int(v) for v in args.camera.lower().split("x"))
    iw, ih = input_size(cw, ch, args.size)
    torch.manual_seed(args.seed)
    net = DepthAnythingV2(args.encoder).eval()
    if args.checkpoint:
        net.load_state_dict(torch.load(args.checkpoint, map_location="cpu"))
    params = sum(p.numel() for p in net.parameters())
    args.out.mkdir(parents=True, exist_ok=True)
    with torch.no_grad():
        torch.onnx.export(net, (torch.zeros(1, 3, ih, iw),), str(args.out / "model.onnx"), input_names=["image"],
                          output_names=["disparity"], opset_version=17, dynamo=False)
    weights = args.checkpoint.name if args.checkpoint else f"random (seed {args.seed})"
    (args.out / "depth_model.yaml").write_text(
        f"# tools/make_dav2_onnx.py --encoder {args.encoder} --camera {args.camera} --size {args.size}; "
        f"weights: {weights}; graph input {iw}x{ih}\n"
        f"name: depth_anything_v2_{args.encoder}\n"
        f"input: {{name: image, size: {args.size}, multiple_of: {PATCH}, resize: bilinear, channel_order: rgb,\n"
        f"        mean: {MEAN}, std: {STD}}}\n"
        f"output: {{name: disparity, kind: relative_disparity, max_depth_m: {args.max_depth}}}\n")
    if args.reference:
        # depth_node's input path: Pillow's bilinear resize of the 8-bit image (navid_core::resize
        # is bit-exact with it), then ImageNet's mean and std.
        resized = np.asarray(Image.fromarray(formula_image(cw, ch)).resize((iw, ih), Image.BILINEAR))
        x = torch.from_numpy(resized.copy()).permute(2, 0, 1)[None].float() / 255.0
        x = (x - torch.tensor(MEAN)[None, :, None, None]) / torch.tensor(STD)[None, :, None, None]
        with torch.no_grad():
            d = net(x)[None]
        d = F.interpolate(d, size=(ch, cw), mode="bilinear", align_corners=False, antialias=False)[0, 0]
        d.numpy().astype("<f4").tofile(args.out / "reference_disparity.f32")
    print(f"{args.encoder}: {params / 1e6:.2f} M parameters, input {iw}x{ih} -> {args.out}")


if __name__ == "__main__":
    main()
