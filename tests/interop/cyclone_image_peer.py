#!/usr/bin/env python3
"""A Cyclone DDS peer (PyPI `cyclonedds`, the DDS of rmw_cyclonedds) for navid's interop test.

    cyclone_image_peer.py receive COUNT TOPIC   # take COUNT navid images, verify every byte
    cyclone_image_peer.py publish COUNT TOPIC   # publish COUNT verifiable images for navid

It speaks sensor_msgs/msg/Image exactly as an rclpy node on rmw_cyclonedds would: DDS type
`sensor_msgs::msg::dds_::Image_`, topic `rt<TOPIC>`, reliable QoS. Frames follow image_probe's
format (navid_probe::frame_payload): the sequence number, then xorshift64* bytes from
(seed, seq). The peer stays on loopback with multicast off (see CYCLONE_CONFIG).
Exit code 0 only if every frame arrived intact and in order.
"""
import os
import sys
import time
from dataclasses import dataclass

CYCLONE_CONFIG = """<CycloneDDS><Domain id="any"><General>
<Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>
<AllowMulticast>false</AllowMulticast></General>
<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>30</MaxAutoParticipantIndex>
<Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>"""
os.environ["CYCLONEDDS_URI"] = CYCLONE_CONFIG

from cyclonedds.core import Qos, Policy  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import int32, uint32, uint8, sequence  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: Header
    height: uint32
    width: uint32
    encoding: str
    is_bigendian: uint8
    step: uint32
    data: sequence[uint8]


MASK = (1 << 64) - 1


def frame_payload(seed: int, seq: int, length: int) -> bytes:
    """The same bytes as navid_probe::frame_payload."""
    out = bytearray(seq.to_bytes(8, "little")[: min(8, length)])
    state = ((seed ^ 0x9E3779B97F4A7C15) + (seq * 0xBF58476D1CE4E5B9)) & MASK | 1
    while len(out) < length:
        state ^= state >> 12
        state ^= (state << 25) & MASK
        state ^= state >> 27
        out += ((state * 0x2545F4914F6CDD1D) & MASK).to_bytes(8, "little")
    return bytes(out[:length])


def main() -> int:
    mode, count, topic_name = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    width, height, seed = 160, 120, 1
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(50))
    participant = DomainParticipant(domain)
    topic = Topic(participant, "rt" + topic_name, Image, qos=qos)
    if mode == "receive":
        reader = DataReader(participant, topic, qos=qos)
        deadline = time.time() + 60
        seen, bad = [], 0
        while len(seen) < count and time.time() < deadline:
            for img in reader.take(N=50):
                data = bytes(img.data)
                seq = int.from_bytes(data[:8], "little")
                ok = (img.width, img.height, img.encoding, img.step) == (width, height, "rgb8", width * 3)
                ok = ok and data == frame_payload(seed, seq, width * height * 3)
                bad += 0 if ok else 1
                seen.append(seq)
            time.sleep(0.01)
        in_order = seen == sorted(seen) and len(set(seen)) == len(seen)
        print(f"cyclone peer received {len(seen)}/{count} frames, {bad} corrupt, in order: {in_order}")
        return 0 if len(seen) >= count and bad == 0 and in_order else 1
    writer = DataWriter(participant, topic, qos=qos)
    deadline = time.time() + 30
    while not writer.get_matched_subscriptions() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    for seq in range(count):
        now = time.time()
        stamp = Time(sec=int(now), nanosec=int((now % 1) * 1e9))
        writer.write(Image(Header(stamp, "camera_link"), height, width, "rgb8", 0, width * 3,
                           list(frame_payload(seed, seq, width * height * 3))))
        time.sleep(0.1)
    time.sleep(2.0)
    print(f"cyclone peer published {count} frames")
    return 0


if __name__ == "__main__":
    sys.exit(main())
