"""Tests of the training package (needs torch): `PYTHONPATH=training python3 -m unittest discover -s training/tests`."""
import shutil
import tempfile
import unittest
from pathlib import Path

import numpy as np

from navid_training.data import DataError, is_validation, read_episode
from navid_training.samples import EpisodeSet, Sampler, SamplingConfig, normalised_deltas, positions_along_path

ROOT = Path(__file__).resolve().parents[2]
BAG = ROOT / "bags" / "sim_indoor_episode.mcap"


class EpisodeReading(unittest.TestCase):
    def test_bundled_bag_gives_frames_and_poses(self):
        ep = read_episode(BAG, (96, 96), 4.0)
        self.assertEqual(ep.frames.shape, (142, 96, 96, 3))
        self.assertEqual(ep.poses.shape, (142, 3))
        self.assertTrue(np.all(np.diff(ep.stamps) > 0.2))
        self.assertLess(np.abs(ep.poses[0, :2]).max(), 0.05, "odometry starts at the origin")

    def test_resampling_to_a_lower_rate(self):
        ep = read_episode(BAG, (32, 32), 2.0)
        self.assertEqual(len(ep.frames), 71)
        self.assertTrue(np.allclose(np.diff(ep.stamps), 0.5))

    def test_a_corrupt_log_is_a_clear_error(self):
        with tempfile.TemporaryDirectory() as d:
            bad = Path(d) / "bad.mcap"
            bad.write_bytes(BAG.read_bytes()[:5000])
            with self.assertRaises(DataError) as e:
                read_episode(bad, (32, 32), 4.0)
            self.assertIn("bad.mcap", str(e.exception))


class Sampling(unittest.TestCase):
    def episode_set(self, tmp: Path):
        # Robot drives along +y (yaw pi/2) at 0.1 m per frame: straight ahead in its own frame.
        n = 40
        poses = np.stack([np.zeros(n), 0.1 * np.arange(n), np.full(n, np.pi / 2)], axis=1)
        frames = np.arange(n, dtype=np.uint8)[:, None, None, None] * np.ones((1, 4, 4, 3), np.uint8)
        for name in ("a-0", "b-0"):
            np.savez(tmp / f"{name}.npz", frames=frames, poses=poses, stamps=np.arange(n) * 0.25)
        return EpisodeSet(sorted(tmp.glob("*.npz")))

    def test_labels_are_in_the_robot_frame_and_goals_ahead(self):
        with tempfile.TemporaryDirectory() as d:
            cfg = SamplingConfig(metric_spacing_m=0.1, negative_prob=0.0)
            s = Sampler(self.episode_set(Path(d)), cfg)
            b = s.batch(np.random.default_rng(0), 64)
            amin, amax = np.array(cfg.action_min), np.array(cfg.action_max)
            deltas = (b["actions"] + 1) / 2 * (amax - amin) + amin
            cur = b["obs"][:, -1, 0, 0, 0].astype(int)
            full = cur + 8 <= 39
            self.assertTrue(np.allclose(deltas[full, :, 0], 1.0, atol=1e-5), "one unit forward per step")
            self.assertTrue(np.allclose(deltas[:, :, 1], 0.0, atol=1e-5), "nothing sideways")
            goal = b["goal"][:, 0, 0, 0].astype(int)
            self.assertTrue(np.array_equal(goal - cur, b["distance"].astype(int)))
            self.assertTrue(np.all((b["distance"] >= 0) & (b["distance"] <= 20)))
            ctx = b["obs"][:, :, 0, 0, 0].astype(int)
            self.assertTrue(np.array_equal(ctx - cur[:, None], np.tile(np.arange(-3, 1), (64, 1))), "oldest first")

    @staticmethod
    def turning_episode(d: Path, yaw_from: float, turn: int = 12, n: int = 40):
        """`turn` frames turning in place by pi/2 from `yaw_from` (yaw wrapped to [-pi, pi]), then
        0.1 m per frame along +y; the episode set and its poses."""
        yaw = np.angle(np.exp(1j * np.concatenate([np.linspace(yaw_from, yaw_from + np.pi / 2, turn),
                                                    np.full(n - turn, yaw_from + np.pi / 2)])))
        y = np.concatenate([np.zeros(turn), 0.1 * np.arange(1, n - turn + 1)])
        poses = np.stack([np.zeros(n), y, yaw], axis=1)
        frames = np.arange(n, dtype=np.uint8)[:, None, None, None] * np.ones((1, 4, 4, 3), np.uint8)
        np.savez(d / "turn-0.npz", frames=frames, poses=poses, stamps=np.arange(n) * 0.25)
        return EpisodeSet([d / "turn-0.npz"]), poses

    def test_path_labels_point_the_way_while_the_expert_turns_in_place(self):
        n = 40
        with tempfile.TemporaryDirectory() as d:
            ep, poses = self.turning_episode(Path(d), 0.0, n=n)
            yaw = poses[:, 2]
            cur = np.array([3])
            for labels, want in (("time", np.zeros((8, 2))),
                                 ("path", 0.1 * np.arange(1, 9)[:, None] * [np.sin(yaw[3]), np.cos(yaw[3])])):
                cfg = SamplingConfig(negative_prob=0.0, waypoints=labels)
                b = Sampler(ep, cfg).batch(np.random.default_rng(0), 1, choice=cur - 3)
                amin, amax = np.array(cfg.action_min), np.array(cfg.action_max)
                local = np.cumsum((b["actions"][0] + 1) / 2 * (amax - amin) + amin, axis=0) * 0.1
                self.assertTrue(np.allclose(local, want, atol=1e-5), f"{labels}: {local}")
            # Past the episode's end the path labels stay at its last position.
            end = positions_along_path(ep, np.array([n - 3]), np.array([n]), 8, 0.1)[0]
            self.assertTrue(np.allclose(end[2:], poses[-1, :2]) and np.allclose(end[0], poses[-2, :2]))

    def test_turn_share_draws_that_share_of_a_batch_from_turns_in_place(self):
        # The turn passes yaw pi, where the yaw wraps to -pi.
        with tempfile.TemporaryDirectory() as d:
            ep, _ = self.turning_episode(Path(d), 3.0)
            uniform = Sampler(ep, SamplingConfig(negative_prob=0.0))
            # Frames 3..7 stay put for the next 4 frames while turning (the context needs frames
            # 0..2 first); the wrap from +pi to -pi must read as the small turn it is.
            turns = [3, 4, 5, 6, 7]
            self.assertEqual(sorted(uniform.index[uniform.turn_in_place].tolist()), turns)
            cur = lambda s: s.batch(np.random.default_rng(5), 4000)["obs"][:, -1, 0, 0, 0].astype(int)
            share = lambda s: np.mean(np.isin(cur(s), turns))
            self.assertLess(share(uniform), 0.2)  # 5 of 36 frames
            over = Sampler(ep, SamplingConfig(negative_prob=0.0, turn_share=0.5))
            self.assertGreater(share(over), 0.5)  # 0.5 + 0.5 * 5/36
            self.assertLess(share(over), 0.65)
            with self.assertRaises(ValueError):
                Sampler(ep, SamplingConfig(turn_share=1.0))

    def test_negatives_come_from_other_episodes(self):
        with tempfile.TemporaryDirectory() as d:
            s = Sampler(self.episode_set(Path(d)), SamplingConfig(negative_prob=1.0, goal_mask_prob=0.0))
            b = s.batch(np.random.default_rng(1), 32)
            self.assertTrue(np.all(b["distance"] == 20))
            self.assertFalse(b["action_valid"].any(), "a wrong goal seen teaches no actions")

    def test_point_goals_are_later_positions_in_the_robot_frame(self):
        with tempfile.TemporaryDirectory() as d:
            cfg = SamplingConfig(negative_prob=1.0, goal_mask_prob=0.0, point_goal_prob=1.0)
            b = Sampler(self.episode_set(Path(d)), cfg).batch(np.random.default_rng(3), 256)
            self.assertTrue(b["goal_is_point"].all())
            self.assertTrue(b["action_valid"].all(), "a point goal is never a negative")
            cur = b["obs"][:, -1, 0, 0, 0].astype(int)
            ahead = b["point_goal"][:, 0] / 0.1
            # Straight ahead (+x in the robot frame), 1 step or more, never past the episode's end.
            self.assertTrue(np.allclose(b["point_goal"][:, 1], 0.0, atol=1e-5))
            self.assertTrue(np.all(ahead > 0.99) and np.all(cur + np.round(ahead) <= 39))
            self.assertTrue(np.any(ahead > cfg.max_goal + 0.5), "far goals reach past max_goal")

    def test_without_point_goals_the_batch_draws_as_before(self):
        with tempfile.TemporaryDirectory() as d:
            s = Sampler(self.episode_set(Path(d)), SamplingConfig())
            a, b = s.batch(np.random.default_rng(4), 16), s.batch(np.random.default_rng(4), 16)
            self.assertNotIn("point_goal", a)
            self.assertTrue(all(np.array_equal(a[k], b[k]) for k in a))

    def test_normalisation_inverts(self):
        wp = np.cumsum(np.random.default_rng(2).uniform(-1, 1, (5, 8, 2)), axis=1)
        n = normalised_deltas(wp, (-2.5, -4), (5, 4))
        back = np.cumsum((n + 1) / 2 * (np.array([5, 4]) - np.array([-2.5, -4])) + np.array([-2.5, -4]), axis=1)
        self.assertTrue(np.allclose(back, wp))

    def test_validation_split_is_stable(self):
        names = [f"episode_{i:05d}" for i in range(1000)]
        held = [n for n in names if is_validation(n, 0.05)]
        self.assertTrue(20 < len(held) < 80)
        self.assertEqual(held, [n for n in names if is_validation(n, 0.05)])


class Training(unittest.TestCase):
    def test_an_interrupted_run_resumes_to_the_same_weights(self):
        from navid_training.train import main

        with tempfile.TemporaryDirectory() as d:
            d = Path(d)
            data = d / "data"
            data.mkdir()
            # Names that land in both splits at a fraction of 0.5.
            names = [f"log_{i}" for i in range(40)]
            train = next(n for n in names if not is_validation(n, 0.5))
            val = next(n for n in names if is_validation(n, 0.5))
            for n in (train, val):
                shutil.copy(BAG, data / f"{n}.mcap")
            common = ["--data", str(data), "--cache", str(d / "cache"), "--preset", "tiny", "--steps", "6",
                      "--val-fraction", "0.5", "--val-every", "3", "--val-batches", "1", "--batch", "8",
                      "--checkpoint-every", "100", "--threads", "1"]
            main(common + ["--out", str(d / "straight")])
            main(common + ["--out", str(d / "resumed"), "--stop-after", "4"])
            main(common + ["--out", str(d / "resumed")])
            a = (d / "straight" / "model.safetensors").read_bytes()
            b = (d / "resumed" / "model.safetensors").read_bytes()
            self.assertEqual(a, b)
            log = (d / "resumed" / "train_log.csv").read_text().splitlines()
            self.assertEqual(len(log), 3, "header + validations at steps 3 and 6")


    def test_a_warm_start_keeps_the_weights_it_is_given_and_starts_the_point_encoder_fresh(self):
        import torch

        from navid_training.export import export_model, load_model_dir
        from navid_training.model import Policy
        from navid_training.samples import SamplingConfig as Cfg
        from navid_training.train import PRESETS, init_from_model_dir

        arch = dict(PRESETS["tiny"])
        without = {k: v for k, v in arch.items() if k != "point_goal_hidden"}
        torch.manual_seed(5)
        old = Policy(**without)
        with tempfile.TemporaryDirectory() as d:
            export_model(Path(d), "old", old.state_dict(), without, Cfg(), (32, 32))
            torch.manual_seed(6)
            new = Policy(**arch)
            init_from_model_dir(new, Path(d))
            for k, v in old.state_dict().items():
                self.assertTrue(torch.equal(new.state_dict()[k], v), k)
            obs, goal = torch.randn(2, 12, 32, 32), torch.randn(2, 3, 32, 32)
            point = torch.tensor([[3.0, 1.0], [3.0, 1.0]])
            unmasked = torch.zeros(2, dtype=torch.long)
            image = new.vision_encoder(obs, goal, unmasked)
            mixed = new.vision_encoder(obs, goal, unmasked, point, torch.tensor([False, True]))
            self.assertTrue(torch.allclose(mixed[0], image[0]), "an image goal is untouched")
            self.assertFalse(torch.allclose(mixed[1], image[1]), "a point goal gives its own condition")
            export_model(Path(d), "new", new.state_dict(), arch, Cfg(), (32, 32))
            doc, loaded = load_model_dir(Path(d))
            self.assertEqual(doc["point_goal"]["hidden"], 16)
            again = loaded.vision_encoder(obs, goal, unmasked, point, torch.tensor([False, True]))
            self.assertTrue(torch.allclose(again, mixed, atol=1e-6))
            # A model of another shape is refused with the tensors that do not fit.
            with self.assertRaises(SystemExit):
                init_from_model_dir(Policy(**dict(arch, d_model=64)), Path(d))


class DepthModel(unittest.TestCase):
    def test_depth_pairs_from_the_bundled_bag(self):
        from navid_training.depth import MAX_DEPTH_M, read_depth_pairs

        rgb, depth = read_depth_pairs(BAG, 10)
        self.assertEqual(rgb.shape, (15, 120, 160, 3))
        self.assertEqual(depth.shape, (15, 120, 160))
        self.assertTrue(np.all(np.isfinite(depth.astype(np.float32))))
        self.assertLessEqual(float(depth.max()), MAX_DEPTH_M)

    def test_metrics_of_a_perfect_and_a_wrong_model(self):
        import torch

        from navid_training.depth import metrics

        depth = np.full((2, 8, 8), 2.0, np.float16)
        rgb = np.zeros((2, 8, 8, 3), np.uint8)
        perfect = lambda x: torch.full((x.shape[0], 1, 8, 8), 2.0)  # noqa: E731
        m = metrics(perfect, rgb, depth)
        self.assertEqual((m["abs_rel"], m["delta_1_25"], m["pixels"]), (0.0, 1.0, 128))
        m = metrics(lambda x: torch.full((x.shape[0], 1, 8, 8), 3.0), rgb, depth)
        self.assertAlmostEqual(m["abs_rel"], 0.5)
        self.assertEqual(m["delta_1_25"], 0.0)

    def test_gradient_loss_ignores_a_global_scale_and_sees_a_misplaced_edge(self):
        import torch

        from navid_training.depth import gradient_loss

        valid = torch.ones(1, 16, 16, dtype=torch.bool)
        self.assertEqual(gradient_loss(torch.full((1, 16, 16), 0.3), valid).item(), 0.0, "a constant log ratio")
        step = torch.zeros(1, 16, 16)
        step[:, :, 8:] = 0.5  # the depth edge one column off: the residual jumps there
        self.assertGreater(gradient_loss(step, valid).item(), 0.0)
        valid[:, :, 6:10] = False  # no valid pair across the jump: nothing to match
        self.assertEqual(gradient_loss(step, valid).item(), 0.0)

    def test_error_head_loss_is_least_at_the_true_error_and_leaves_depth_alone(self):
        import torch

        from navid_training.depth import loss_fn

        target = torch.full((1, 4, 4), 2.0)
        log_pred = (torch.log(target) + 0.1).requires_grad_()  # every pixel 10 % (in log) too far
        losses = {}
        for e in (0.02, 0.1, 0.5):
            log_error = torch.full((1, 4, 4), np.log(e), requires_grad=True)
            losses[e] = loss_fn(log_pred, target, log_error).item()
        self.assertLess(losses[0.1], min(losses[0.02], losses[0.5]))
        # The residual is detached in the error term: depth's gradient is the plain L1's.
        log_error = torch.full((1, 4, 4), np.log(0.02), requires_grad=True)
        loss_fn(log_pred, target, log_error).backward()
        self.assertTrue(torch.allclose(log_pred.grad, torch.full((1, 4, 4), 1 / 16)))

    @unittest.skipUnless(__import__("importlib").util.find_spec("onnx"), "pip install onnx")
    def test_warm_start_from_an_exported_model_gives_its_outputs(self):
        import torch

        from navid_training.depth import DepthNet, export_onnx, init_from_onnx

        torch.manual_seed(3)
        x = torch.randn(1, 3, 32, 48)
        with tempfile.TemporaryDirectory() as d:
            one = DepthNet().eval()
            for m in one.modules():  # not GroupNorm's identity init, so the test sees its weights
                if isinstance(m, torch.nn.GroupNorm):
                    torch.nn.init.uniform_(m.weight, 0.5, 1.5)
                    torch.nn.init.uniform_(m.bias, -0.5, 0.5)
            export_onnx(one, Path(d), 32, 48, {})
            two = DepthNet(uncertainty=True)
            init_from_onnx(two, Path(d) / "model.onnx")
            depth, error = two.eval()(x)
            self.assertTrue(torch.allclose(depth, one(x), atol=1e-5), "the depth channel is the exported model's")
            self.assertTrue(torch.allclose(error, torch.full_like(error, 0.05)), "the new error channel starts flat")
            export_onnx(two, Path(d), 32, 48, {})
            import yaml

            doc = yaml.safe_load((Path(d) / "depth_model.yaml").read_text())
            self.assertEqual(doc["output"]["uncertainty"], {"name": "uncertainty", "kind": "log_abs_error"})
            with self.assertRaises(ValueError):
                init_from_onnx(DepthNet(widths=(16, 32, 64, 64)), Path(d) / "model.onnx")

    @unittest.skipUnless(__import__("importlib").util.find_spec("onnxruntime"), "pip install onnxruntime")
    def test_bundled_onnx_model_sees_the_bundled_episode(self):
        import onnxruntime

        from navid_training.depth import read_depth_pairs, to_input

        rgb, depth = read_depth_pairs(BAG, 20)
        session = onnxruntime.InferenceSession(str(ROOT / "models" / "navid_depth" / "model.onnx"))
        pred = np.concatenate([session.run(None, {"image": to_input(rgb[i:i + 1]).numpy()})[0][:, 0] for i in range(len(rgb))])
        t = depth.astype(np.float32)
        m = (t > 0.05) & (t < 10.0)
        abs_rel = float(np.mean(np.abs(pred[m] - t[m]) / t[m]))
        self.assertEqual(pred.shape, t.shape)
        self.assertLess(abs_rel, 0.2, f"AbsRel {abs_rel:.3f} on the bundled episode")

    def test_a_card_section_goes_before_the_limits_and_replaces_one_of_its_title(self):
        from navid_training.depth import append_card_section

        result = {"frames": 3, "pixels": 1200, "abs_rel": 0.25, "delta_1_25": 0.5, "kept_share": 0.4, "kept_abs_rel": 0.1}
        with tempfile.TemporaryDirectory() as d:
            card = Path(d) / "MODEL_CARD.md"
            card.write_text("# Model card: x\n\n## Evaluation worlds\n\nrow\n\n## Limits\n\n- sim only\n")
            append_card_section(Path(d), "Close-up views", result, "cmd one", None)
            append_card_section(Path(d), "Close-up views", {**result, "abs_rel": 0.125}, "cmd two", None)
            text = card.read_text()
        self.assertEqual(text.count("## Close-up views"), 1, text)
        self.assertIn("cmd two", text)
        self.assertNotIn("cmd one", text)
        self.assertIn("| 3 | 1,200 | 0.1250 | 0.5000 | 0.400 | 0.1000 |", text)
        self.assertLess(text.index("## Evaluation worlds"), text.index("## Close-up views"))
        self.assertLess(text.index("## Close-up views"), text.index("## Limits"))


if __name__ == "__main__":
    unittest.main()
