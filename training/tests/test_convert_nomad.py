"""tools/convert_nomad.py on a NoMaD-shaped checkpoint (random weights, DataParallel names, the
orphan sa_layer), and candle (`navid model run`) against PyTorch on the converted file."""
import os
import shutil
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file

from navid_training.model import Policy

ROOT = Path(__file__).resolve().parents[2]
TOOL = ROOT / "tools" / "convert_nomad.py"


def navid_binary():
    for d in (os.environ.get("CARGO_TARGET_DIR"), str(ROOT / "target")):
        for profile in ("release", "debug"):
            if d and (Path(d) / profile / "navid").exists():
                return Path(d) / profile / "navid"
    return None


class ConvertNomad(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        torch.manual_seed(0)
        cls.net = Policy(encoder="efficientnet_b0").eval()
        cls.tmp = Path(tempfile.mkdtemp())
        state = {f"module.{k}": v for k, v in cls.net.state_dict().items()}
        state["module.vision_encoder.sa_layer.linear1.weight"] = torch.zeros(3, 3)
        torch.save(state, cls.tmp / "nomad.pth")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp)

    def convert(self, src, out):
        return subprocess.run([sys.executable, str(TOOL), str(src), str(out)], capture_output=True, text=True)

    def test_names_are_plain_and_orphans_gone(self):
        out = self.tmp / "conv" / "model.safetensors"
        r = self.convert(self.tmp / "nomad.pth", out)
        self.assertEqual(r.returncode, 0, r.stderr)
        t = load_file(str(out))
        self.assertIn("vision_encoder.obs_encoder._blocks.15._depthwise_conv.weight", t)
        self.assertFalse(any(k.startswith("module.") or "sa_layer" in k or k.endswith("pos_enc") for k in t))
        self.assertEqual(len(t), len([n for n, _ in self.net.named_parameters()]))

    def test_another_network_is_refused_with_names(self):
        small = Policy()  # the compact-CNN layout
        torch.save(small.state_dict(), self.tmp / "small.pth")
        r = self.convert(self.tmp / "small.pth", self.tmp / "x.safetensors")
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("_conv_stem.weight: missing", r.stderr)
        (self.tmp / "junk.pth").write_bytes(b"not a checkpoint")
        r = self.convert(self.tmp / "junk.pth", self.tmp / "y.safetensors")
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("cannot read", r.stderr)

    @unittest.skipIf(navid_binary() is None, "build navid (cargo build --release -p navid) for the candle check")
    def test_candle_matches_pytorch_on_the_converted_checkpoint(self):
        model = self.tmp / "model"
        r = self.convert(self.tmp / "nomad.pth", model / "model.safetensors")
        self.assertEqual(r.returncode, 0, r.stderr)
        shutil.copy(ROOT / "models" / "nomad" / "model.yaml", model / "model.yaml")
        g = torch.Generator().manual_seed(1)
        inputs = {"obs": torch.randn((2, 12, 96, 96), generator=g), "goal": torch.randn((2, 3, 96, 96), generator=g),
                  "goal_mask": torch.tensor([0.0, 1.0]), "sample": torch.randn((2, 8, 2), generator=g),
                  "timestep": torch.tensor([9.0, 3.0])}
        save_file(inputs, str(self.tmp / "in.safetensors"))
        r = subprocess.run([str(navid_binary()), "model", "run", str(model), "--inputs", str(self.tmp / "in.safetensors"),
                            "--out", str(self.tmp / "out.safetensors")], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        ours = load_file(str(self.tmp / "out.safetensors"))
        with torch.no_grad():
            cond = self.net.vision_encoder(inputs["obs"], inputs["goal"], inputs["goal_mask"].long())
            noise = self.net.noise_pred_net(inputs["sample"], inputs["timestep"].long(), cond)
            dist = self.net.dist_pred_net(cond)
        for name, ref in (("condition", cond), ("noise", noise), ("distance", dist)):
            self.assertLess((ours[name] - ref).abs().max().item(), 1e-4, name)


if __name__ == "__main__":
    unittest.main()
