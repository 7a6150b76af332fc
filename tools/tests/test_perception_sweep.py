"""tools/perception_sweep.py without DDS: the launch config it writes, and resuming."""
import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import perception_sweep  # noqa: E402


class LaunchConfig(unittest.TestCase):
    def test_depth_parameters_override_and_the_replay_is_lockstepped_on_its_own_domain(self):
        cfg = perception_sweep.launch_config("runs/t/guided.mcap", "out.mcap.part", 157, {"max_disagreement": 0.03})
        self.assertEqual(cfg["env"]["ROS_DOMAIN_ID"], "157")
        nodes = {n["kind"]: n for n in cfg["nodes"]}
        self.assertEqual(nodes["depth"]["params"]["max_disagreement"], 0.03)
        self.assertFalse(nodes["depth"]["params"]["drop_frames"])
        self.assertEqual(nodes["costmap"]["params"]["pose_tolerance_s"], 0.0)
        replay = nodes["replay"]
        self.assertTrue(replay["required"])
        self.assertEqual(replay["params"]["lockstep_inputs"], ["/camera/image_raw"])
        self.assertEqual(replay["params"]["lockstep_outputs"], ["/costmap/grid"])
        self.assertIn("/sim/pose", replay["params"]["topics"])
        self.assertTrue(os.path.isabs(replay["params"]["bag"]))
        # What navid costmap score reads.
        for topic in ("/costmap", "/depth/image", "/sim/pose"):
            self.assertIn(topic, nodes["record"]["params"]["topics"])

    def test_a_finished_replay_is_kept_and_the_trials_world_is_copied(self):
        with tempfile.TemporaryDirectory() as tmp:
            trial = os.path.join(tmp, "runs", "trials", "obstacle_point_indoor_07_000")
            os.makedirs(trial)
            log = os.path.join(trial, "guided.mcap")
            open(log, "wb").close()
            with open(os.path.join(trial, "world.yaml"), "w") as f:
                f.write("name: w\n")
            out = os.path.join(tmp, "sweep")
            done = os.path.join(out, "trials", "obstacle_point_indoor_07_000", "guided.mcap")
            os.makedirs(os.path.dirname(done))
            open(done, "wb").close()
            # A navid that does not exist: the finished replay must not be run again.
            record, status = perception_sweep.replay_one("/nonexistent/navid", out, 0, log, 150, {})
            self.assertEqual((record, status), (done, "kept"))
            self.assertTrue(os.path.exists(os.path.join(os.path.dirname(done), "world.yaml")))


if __name__ == "__main__":
    unittest.main()
