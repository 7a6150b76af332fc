#!/usr/bin/env python3
"""Independent MCAP writers and readers for navid's bag interop tests.

    rosbag_tools.py write-rosbags DIR      # rosbags writes a rosbag2 MCAP bag into DIR
    rosbag_tools.py read-rosbags FILE      # rosbags reads FILE (navid's), decoding every message
    rosbag_tools.py read-mcap FILE         # PyPI mcap + mcap-ros2-support decode every message

The written bag holds 10 sensor_msgs/Image (4x3 rgb8, pixel values from the index), 30
nav_msgs/Odometry (pose.position.x = index) and 5 of a custom type navid does not know
(navid_test_msgs/msg/Blob: uint32 id, uint8[] payload). Readers print one JSON object:
{"counts": {topic: n}, "types": {topic: type}, "checks": [...]} and exit 1 on any decode error.
"""
import json
import sys
from pathlib import Path

import numpy as np

BLOB_DEF = "uint32 id\nuint8[] payload\n"


def write_rosbags(out_dir: str) -> int:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(BLOB_DEF, "navid_test_msgs/msg/Blob"))
    Image = store.types["sensor_msgs/msg/Image"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Odometry = store.types["nav_msgs/msg/Odometry"]
    Blob = store.types["navid_test_msgs/msg/Blob"]
    pwc = store.types["geometry_msgs/msg/PoseWithCovariance"]
    twc = store.types["geometry_msgs/msg/TwistWithCovariance"]
    Pose = store.types["geometry_msgs/msg/Pose"]
    Point = store.types["geometry_msgs/msg/Point"]
    Quat = store.types["geometry_msgs/msg/Quaternion"]
    Twist = store.types["geometry_msgs/msg/Twist"]
    Vec3 = store.types["geometry_msgs/msg/Vector3"]

    path = Path(out_dir) / "rosbags_bag"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        cam = writer.add_connection("/camera/image_raw", "sensor_msgs/msg/Image", typestore=store)
        odom = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=store)
        blob = writer.add_connection("/blob", "navid_test_msgs/msg/Blob", typestore=store)
        t0 = 1_700_000_000_000_000_000
        for i in range(30):
            t = t0 + i * 100_000_000
            stamp = Time(sec=t // 10**9, nanosec=t % 10**9)
            if i % 3 == 0:
                k = i // 3
                img = Image(Header(stamp, "camera_link"), 3, 4, "rgb8", 0, 12,
                            np.array([(k + j) % 256 for j in range(36)], dtype=np.uint8))
                writer.write(cam, t, store.serialize_cdr(img, "sensor_msgs/msg/Image"))
            o = Odometry(Header(stamp, "odom"), "base_link",
                         pwc(Pose(Point(float(i), 0.0, 0.0), Quat(0.0, 0.0, 0.0, 1.0)), np.zeros(36)),
                         twc(Twist(Vec3(0.5, 0.0, 0.0), Vec3(0.0, 0.0, 0.1)), np.zeros(36)))
            writer.write(odom, t, store.serialize_cdr(o, "nav_msgs/msg/Odometry"))
            if i % 6 == 0:
                b = Blob(i // 6, np.array([1, 2, 3, i], dtype=np.uint8))
                writer.write(blob, t, store.serialize_cdr(b, "navid_test_msgs/msg/Blob"))
    print(next(path.glob("*.mcap")))
    return 0


def read_rosbags(file: str) -> int:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    # AnyReader reads a rosbag2 directory; a bare navid .mcap gets a directory of its own.
    counts, types, checks = {}, {}, []
    with AnyReader([Path(file)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            types[conn.topic] = conn.msgtype
            if conn.msgtype == "sensor_msgs/msg/Image" and len(checks) < 3:
                checks.append({"width": int(msg.width), "height": int(msg.height), "first": int(msg.data[0])})
    print(json.dumps({"counts": counts, "types": types, "checks": checks}))
    return 0


def read_mcap(file: str) -> int:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    counts, types, checks = {}, {}, []
    with open(file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _message, msg in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            types[channel.topic] = schema.name
            if schema.name == "nav_msgs/msg/Odometry" and len(checks) < 3:
                checks.append({"x": msg.pose.pose.position.x, "child": msg.child_frame_id})
    print(json.dumps({"counts": counts, "types": types, "checks": checks}))
    return 0


if __name__ == "__main__":
    mode, arg = sys.argv[1], sys.argv[2]
    sys.exit({"write-rosbags": write_rosbags, "read-rosbags": read_rosbags, "read-mcap": read_mcap}[mode](arg))
