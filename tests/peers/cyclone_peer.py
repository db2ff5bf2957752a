"""A ROS 2 peer on Cyclone DDS (an independent DDS implementation), for the
interop tests. ROS 2 types are declared here by hand from their .msg files,
in the DDS naming ROS 2 uses (`pkg::msg::dds_::Type_` on topic `rt/name`).

  receive   --topic /joint_states --type JointState --expect-file V.yaml --count N
  publish   --topic /joint_states --type JointState --values-file V.yaml --count N --rate R
  discovery --expect-node /ns/name
  feet      --count N    (feet from /robot_description + /tf against /foot_contacts/points)

Each prints one JSON object on stdout. Needs CYCLONEDDS_URI with
ParticipantIndex=auto on a loopback without multicast (see README).
"""

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass

import yaml
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, float64, int32, sequence, uint8, uint16, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = None
    frame_id: str = ""


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header = None
    name: sequence[str] = None
    position: sequence[float64] = None
    velocity: sequence[float64] = None
    effort: sequence[float64] = None


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3 = None
    angular: Vector3 = None


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = None
    orientation: Quaternion = None


@dataclass
class MultiArrayDimension(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayDimension_"):
    label: str = ""
    size: uint32 = 0
    stride: uint32 = 0


@dataclass
class MultiArrayLayout(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayLayout_"):
    dim: sequence[MultiArrayDimension] = None
    data_offset: uint32 = 0


@dataclass
class Float32MultiArray(IdlStruct, typename="std_msgs::msg::dds_::Float32MultiArray_"):
    layout: MultiArrayLayout = None
    data: sequence[float32] = None


@dataclass
class GridMapInfo(IdlStruct, typename="grid_map_msgs::msg::dds_::GridMapInfo_"):
    resolution: float64 = 0.0
    length_x: float64 = 0.0
    length_y: float64 = 0.0
    pose: Pose = None


@dataclass
class GridMap(IdlStruct, typename="grid_map_msgs::msg::dds_::GridMap_"):
    header: Header = None
    info: GridMapInfo = None
    layers: sequence[str] = None
    basic_layers: sequence[str] = None
    data: sequence[Float32MultiArray] = None
    outer_start_index: uint16 = 0
    inner_start_index: uint16 = 0


@dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: array[uint8, 16] = None  # 16 bytes since Iron/Jazzy (24 in Humble)


@dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: str = ""
    node_name: str = ""
    reader_gid_seq: sequence[Gid] = None
    writer_gid_seq: sequence[Gid] = None


@dataclass
class ParticipantEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    gid: Gid = None
    node_entities_info_seq: sequence[NodeEntitiesInfo] = None


@dataclass
class Clock(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    clock: Time = None


@dataclass
class NotAJointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    """Claims the JointState type name but is one byte: malformed for any real reader."""
    junk: uint8 = 0


@dataclass
class Imu(IdlStruct, typename="sensor_msgs::msg::dds_::Imu_"):
    header: Header = None
    orientation: Quaternion = None
    orientation_covariance: array[float64, 9] = None
    angular_velocity: Vector3 = None
    angular_velocity_covariance: array[float64, 9] = None
    linear_acceleration: Vector3 = None
    linear_acceleration_covariance: array[float64, 9] = None


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose = None
    covariance: array[float64, 36] = None


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist = None
    covariance: array[float64, 36] = None


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header = None
    child_frame_id: str = ""
    pose: PoseWithCovariance = None
    twist: TwistWithCovariance = None


@dataclass
class FootContacts(IdlStruct, typename="acrobotics_msgs::msg::dds_::FootContacts_"):
    header: Header = None
    names: sequence[str] = None
    in_contact: sequence[bool] = None
    normal_force: sequence[float64] = None
    body_contacts: sequence[str] = None


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3 = None
    rotation: Quaternion = None


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header = None
    child_frame_id: str = ""
    transform: Transform = None


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped] = None


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str = ""


@dataclass
class Log(IdlStruct, typename="rcl_interfaces::msg::dds_::Log_"):
    stamp: Time = None
    level: uint8 = 0
    name: str = ""
    msg: str = ""
    file: str = ""
    function: str = ""
    line: uint32 = 0


@dataclass
class PoseArray(IdlStruct, typename="geometry_msgs::msg::dds_::PoseArray_"):
    header: Header = None
    poses: sequence[Pose] = None


TYPES = {"JointState": JointState, "Twist": Twist, "GridMap": GridMap, "Imu": Imu, "Odometry": Odometry,
         "FootContacts": FootContacts, "TFMessage": TFMessage, "Clock": Clock,
         "String": String, "Log": Log, "PoseArray": PoseArray}


def rates(args, participant):
    """Counts messages per topic over --duration s (after the first message of
    each) and keeps the last one: {topic: {rate, count, last}}."""
    best_effort = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(50))
    readers = {}
    for spec in args.topics:
        name, type_name = spec.split(":")
        readers[name] = DataReader(participant, Topic(participant, "rt" + name, TYPES[type_name]), qos=best_effort)
    first, count, last = {}, {n: 0 for n in readers}, {}
    deadline = time.monotonic() + args.timeout
    while time.monotonic() < deadline:
        now = time.monotonic()
        for name, reader in readers.items():
            for sample in reader.take(N=256):
                if not isinstance(sample, IdlStruct):
                    continue
                if name not in first:
                    first[name] = now
                elif now - first[name] <= args.duration:
                    count[name] += 1
                last[name] = sample
        if first and all(n in first and time.monotonic() - first[n] > args.duration for n in readers):
            break
        time.sleep(0.001)
    out = {}
    for name in readers:
        out[name] = {"rate": count[name] / args.duration if name in first else 0.0, "count": count[name],
                     "last": to_plain(last[name]) if name in last else None}
    print(json.dumps(out, default=float))


def arrivals(args, participant):
    """Records when each message arrives (monotonic seconds) and its plain value."""
    reader = DataReader(participant, Topic(participant, "rt" + args.topic, TYPES[args.type]), qos=reliable_qos())
    deadline = time.monotonic() + args.timeout
    seen = []
    while len(seen) < args.count and time.monotonic() < deadline:
        for sample in reader.take(N=64):
            if isinstance(sample, IdlStruct):
                seen.append({"t": time.monotonic(), "value": to_plain(sample)})
        time.sleep(0.0002)
    print(json.dumps(seen))


def grid_check(args, participant):
    """Decodes a GridMap by grid_map's own rules (cell (0,0) at the +x,+y
    corner, rows along -x, columns along -y, column-major storage) and compares
    the cells under the given points with the expected heights."""
    reader = DataReader(participant, Topic(participant, "rt" + args.topic, GridMap),
                        qos=Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1)))
    deadline = time.monotonic() + args.timeout
    message = None
    while message is None and time.monotonic() < deadline:
        for sample in reader.take(N=8):
            if isinstance(sample, IdlStruct):
                message = sample
        time.sleep(0.01)
    if message is None:
        print(json.dumps({"error": "no GridMap received"}))
        sys.exit(1)
    info = message.info
    layer = message.layers.index("elevation")
    array = message.data[layer]
    dims = {d.label: d.size for d in array.layout.dim}
    rows, cols = dims["row_index"], dims["column_index"]
    assert array.layout.dim[0].label == "column_index", array.layout.dim
    with open(args.points_file, encoding="utf-8") as f:
        points = yaml.safe_load(f)
    cx, cy, r = info.pose.position.x, info.pose.position.y, info.resolution
    compared, bad = 0, []
    for x, y, expected in points:
        row = int(math.floor((cx + info.length_x / 2 - x) / r))
        col = int(math.floor((cy + info.length_y / 2 - y) / r))
        if not (0 <= row < rows and 0 <= col < cols):
            continue
        value = array.data[col * rows + row]
        compared += 1
        if math.isnan(value) or abs(value - expected) > 0.01:
            bad.append([x, y, expected, value])
    print(json.dumps({"compared": compared, "bad": bad[:10], "bad_count": len(bad), "rows": rows, "cols": cols,
                      "frame_id": message.header.frame_id}))


def to_plain(value):
    if isinstance(value, IdlStruct):
        return {name: to_plain(getattr(value, name)) for name in value.__dataclass_fields__}
    if isinstance(value, (list, tuple)):
        return [to_plain(v) for v in value]
    return value


def from_plain(cls, data):
    """Build an IdlStruct from plain values; missing fields get defaults."""
    hints = cls.__annotations__
    kwargs = {}
    for name, hint in hints.items():
        given = (data or {}).get(name)
        kwargs[name] = build(hint, given)
    return cls(**kwargs)


def build(hint, given):
    if isinstance(hint, type) and issubclass(hint, IdlStruct):
        return from_plain(hint, given)
    inner = getattr(hint, "__metadata__", None)
    if inner and not hasattr(inner[0], "subtype"):  # an annotated primitive, e.g. float64
        return hint.__origin__(given) if given is not None else hint.__origin__()
    if inner:  # sequence[...] / array[...]
        element = inner[0].subtype
        items = given or []
        if isinstance(element, type) and issubclass(element, IdlStruct):
            return [from_plain(element, item) for item in items]
        return list(items)
    if hint is str:
        return given or ""
    return given if given is not None else 0


def differences(expected, actual, path=""):
    """Every field of `expected` compared with `actual` (NaN equals NaN)."""
    if isinstance(expected, dict):
        out = []
        for key, value in expected.items():
            out += differences(value, (actual or {}).get(key), f"{path}.{key}")
        return out
    if isinstance(expected, list):
        if not isinstance(actual, list) or len(actual) != len(expected):
            return [f"{path}: expected {len(expected)} items, got {actual if not isinstance(actual, list) else len(actual)}"]
        out = []
        for i, (e, a) in enumerate(zip(expected, actual)):
            out += differences(e, a, f"{path}[{i}]")
        return out
    if isinstance(expected, float) and isinstance(actual, float):
        if (math.isnan(expected) and math.isnan(actual)) or expected == actual:
            return []
        # float32 fields come back as the nearest float32
        if abs(expected - actual) <= 1e-6 * max(1.0, abs(expected)):
            return []
    elif expected == actual:
        return []
    return [f"{path}: expected {expected!r}, got {actual!r}"]


def reliable_qos(keep_all=True, transient=False):
    policies = [Policy.Reliability.Reliable(duration(seconds=1))]
    policies.append(Policy.History.KeepAll if keep_all else Policy.History.KeepLast(10))
    if transient:
        policies.append(Policy.Durability.TransientLocal)
    return Qos(*policies)


def receive(args, participant):
    cls = TYPES[args.type]
    topic = Topic(participant, "rt" + args.topic, cls)
    reader = DataReader(participant, topic, qos=reliable_qos(transient=args.transient))
    with open(args.expect_file, encoding="utf-8") as f:
        expected = yaml.safe_load(f) or {}
    # Stamps are set by the publisher per message; checked separately.
    expected_header = (expected.get("header") or {}).copy()
    expected_header.pop("stamp", None)
    if "header" in expected:
        expected["header"] = expected_header
    deadline = time.monotonic() + args.timeout
    received, mismatches, stamps = 0, [], []
    while received < args.count and time.monotonic() < deadline:
        samples = reader.take(N=256)
        if not samples:
            time.sleep(0.001)
            continue
        for sample in samples:
            if not isinstance(sample, IdlStruct):
                continue
            plain = to_plain(sample)
            received += 1
            if "header" in plain:
                stamps.append(plain["header"]["stamp"]["sec"] * 10**9 + plain["header"]["stamp"]["nanosec"])
            if len(mismatches) < 10:
                mismatches += differences(expected, plain, args.type)
    # Anything beyond the expected count is an error too.
    time.sleep(0.3)
    # InvalidSample: the writer's unregistration when it leaves, not data.
    extra = [to_plain(s) for s in reader.take(N=1000) if isinstance(s, IdlStruct)]
    if extra:
        print("extra samples:", extra[:3], file=sys.stderr)
    extra = len(extra)
    increasing = all(b > a for a, b in zip(stamps, stamps[1:]))
    print(json.dumps({"received": received, "extra": extra, "mismatches": mismatches[:10],
                      "stamps_increasing": increasing}))


def publish(args, participant):
    cls = TYPES[args.type]
    topic = Topic(participant, "rt" + args.topic, cls)
    writer = DataWriter(participant, topic, qos=reliable_qos(keep_all=False))
    with open(args.values_file, encoding="utf-8") as f:
        values = yaml.safe_load(f) or {}
    deadline = time.monotonic() + args.timeout
    while writer.get_publication_matched_status().current_count == 0:
        if time.monotonic() > deadline:
            print(json.dumps({"sent": 0, "error": "no subscriber matched"}))
            sys.exit(1)
        time.sleep(0.01)
    time.sleep(0.2)
    if args.malformed_first:
        bad_topic = Topic(participant, "rt" + args.topic, NotAJointState)
        bad_writer = DataWriter(participant, bad_topic, qos=reliable_qos(keep_all=False))
        while bad_writer.get_publication_matched_status().current_count == 0:
            time.sleep(0.01)
        time.sleep(0.2)
        for i in range(args.malformed_first):
            bad_writer.write(NotAJointState(junk=i))
            time.sleep(0.02)
    period = 1.0 / args.rate
    start = time.monotonic()
    for i in range(args.count):
        message = from_plain(cls, values)
        if hasattr(message, "header"):
            message.header.stamp = Time(sec=i, nanosec=0)
        writer.write(message)
        next_at = start + (i + 1) * period
        time.sleep(max(0.0, next_at - time.monotonic()))
    time.sleep(0.5)
    print(json.dumps({"sent": args.count}))


def clock(args, participant):
    """Publishes /clock: sim time starts at --start and advances --step per message."""
    topic = Topic(participant, "rt/clock", Clock)
    writer = DataWriter(participant, topic, qos=reliable_qos(keep_all=False))
    start = time.monotonic()
    steps = int(args.duration * args.rate)
    for i in range(steps):
        ns = int(args.start * 1e9) + i * int(args.step * 1e9)
        writer.write(Clock(clock=Time(sec=ns // 10**9, nanosec=ns % 10**9)))
        time.sleep(max(0.0, start + (i + 1) / args.rate - time.monotonic()))
    print(json.dumps({"published": steps}))


def discovery(args, participant):
    topic = Topic(participant, "ros_discovery_info", ParticipantEntitiesInfo)
    reader = DataReader(participant, topic, qos=reliable_qos(transient=True))
    deadline = time.monotonic() + args.timeout
    seen = set()
    while time.monotonic() < deadline:
        for info in reader.take(N=64):
            for node in info.node_entities_info_seq:
                seen.add((node.node_namespace, node.node_name, len(node.reader_gid_seq), len(node.writer_gid_seq)))
        if any(ns.rstrip("/") + "/" + name == args.expect_node for ns, name, _, _ in seen):
            break
        time.sleep(0.01)
    print(json.dumps({"nodes": sorted([{"namespace": ns, "name": n, "readers": r, "writers": w}
                                        for ns, n, r, w in seen], key=lambda d: (d["namespace"], d["name"]))}))


def rotate(q, v):
    """Rotates v by the unit quaternion q = (x, y, z, w)."""
    x, y, z, w = q
    # v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    cx, cy, cz = y * v[2] - z * v[1], z * v[0] - x * v[2], x * v[1] - y * v[0]
    return [v[0] + 2 * (w * cx + y * cz - z * cy), v[1] + 2 * (w * cy + z * cx - x * cz),
            v[2] + 2 * (w * cz + x * cy - y * cx)]


def compose(a, b):
    """Pose a then b, each (translation, quaternion xyzw)."""
    (ta, qa), (tb, qb) = a, b
    t = [p + r for p, r in zip(ta, rotate(qa, tb))]
    x1, y1, z1, w1 = qa
    x2, y2, z2, w2 = qb
    q = (w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
         w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2)
    return t, q


def feet(args, participant):
    """Computes each foot from what a ROS 2 viewer gets: the URDF from the
    latched /robot_description (joined late), each foot sphere's link and
    centre from its collision, and the link's pose from /tf; compares the
    sphere's bottom with the sim's contact point on /foot_contacts/points at
    the same stamp. Prints {matched, max_error_m, feet, description_bytes}."""
    import xml.etree.ElementTree as ET
    description = DataReader(participant, Topic(participant, "rt/robot_description", String),
                             qos=reliable_qos(transient=True))
    tf = DataReader(participant, Topic(participant, "rt/tf", TFMessage), qos=reliable_qos())
    points = DataReader(participant, Topic(participant, "rt/foot_contacts/points", PoseArray),
                        qos=Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(400)))
    deadline = time.monotonic() + args.timeout
    urdf, trees, contacts = None, {}, {}
    matched, worst = 0, 0.0
    while time.monotonic() < deadline and matched < args.count:
        for sample in description.take(N=4):
            if isinstance(sample, IdlStruct):
                urdf = sample.data
        for sample in tf.take(N=64):
            if isinstance(sample, IdlStruct):
                stamp = (sample.transforms[0].header.stamp.sec, sample.transforms[0].header.stamp.nanosec)
                trees[stamp] = sample
        for sample in points.take(N=256):
            if isinstance(sample, IdlStruct):
                contacts[(sample.header.stamp.sec, sample.header.stamp.nanosec)] = sample
        if urdf is None:
            time.sleep(0.005)
            continue
        robot = ET.fromstring(urdf)
        spheres = []
        for name in args.feet:
            for link in robot.iter("link"):
                for collision in link.iter("collision"):
                    if collision.get("name") == name:
                        origin = collision.find("origin")
                        xyz = [float(v) for v in origin.get("xyz").split()] if origin is not None else [0.0] * 3
                        radius = float(collision.find("geometry/sphere").get("radius"))
                        spheres.append((name, link.get("name"), xyz, radius))
        if len(spheres) != len(args.feet):
            raise SystemExit(f"the URDF lacks some of the feet {args.feet}: found {[s[0] for s in spheres]}")
        for stamp in sorted(set(trees) & set(contacts)):
            tree, contact = trees.pop(stamp), contacts.pop(stamp)
            poses = {"odom": ([0.0, 0.0, 0.0], (0.0, 0.0, 0.0, 1.0))}
            for t in tree.transforms:
                parent = poses[t.header.frame_id]
                tr, rot = t.transform.translation, t.transform.rotation
                poses[t.child_frame_id] = compose(parent, ([tr.x, tr.y, tr.z], (rot.x, rot.y, rot.z, rot.w)))
            for (name, link, center, radius), point in zip(spheres, contact.poses):
                p = [point.position.x, point.position.y, point.position.z]
                if any(math.isnan(c) for c in p):
                    continue  # in the air
                translation, rotation = poses[link]
                c = [a + b for a, b in zip(translation, rotate(rotation, center))]
                bottom = [c[0], c[1], c[2] - radius]
                worst = max(worst, math.dist(bottom, p))
            matched += 1
        time.sleep(0.002)
    print(json.dumps({"matched": matched, "max_error_m": worst, "feet": len(args.feet),
                      "description_bytes": len(urdf or "")}))


def main():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("receive")
    r.add_argument("--topic", required=True)
    r.add_argument("--type", required=True, choices=TYPES)
    r.add_argument("--expect-file", required=True)
    r.add_argument("--count", type=int, required=True)
    r.add_argument("--timeout", type=float, default=30.0)
    r.add_argument("--transient", action="store_true",
                   help="transient-local reader: late-joined, it still gets what a latched writer sent before")
    p = sub.add_parser("publish")
    p.add_argument("--topic", required=True)
    p.add_argument("--type", required=True, choices=TYPES)
    p.add_argument("--values-file", required=True)
    p.add_argument("--count", type=int, default=10)
    p.add_argument("--rate", type=float, default=50.0)
    p.add_argument("--timeout", type=float, default=20.0)
    p.add_argument("--malformed-first", type=int, default=0,
                   help="first publish this many one-byte samples under the same type name")
    c = sub.add_parser("clock")
    c.add_argument("--start", type=float, default=1000.0)
    c.add_argument("--step", type=float, default=0.05)
    c.add_argument("--rate", type=float, default=100.0)
    c.add_argument("--duration", type=float, default=10.0)
    rt = sub.add_parser("rates")
    rt.add_argument("topics", nargs="+", help="/topic:Type")
    rt.add_argument("--duration", type=float, default=3.0)
    rt.add_argument("--timeout", type=float, default=30.0)
    a = sub.add_parser("arrivals")
    a.add_argument("--topic", required=True)
    a.add_argument("--type", required=True, choices=TYPES)
    a.add_argument("--count", type=int, required=True)
    a.add_argument("--timeout", type=float, default=30.0)
    g = sub.add_parser("grid-check")
    g.add_argument("--topic", default="/elevation_map")
    g.add_argument("--points-file", required=True)
    g.add_argument("--timeout", type=float, default=30.0)
    d = sub.add_parser("discovery")
    d.add_argument("--expect-node", required=True)
    d.add_argument("--timeout", type=float, default=20.0)
    f = sub.add_parser("feet")
    f.add_argument("--feet", nargs="+", default=["LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"])
    f.add_argument("--count", type=int, default=50, help="stamps with both /tf and contact points to compare")
    f.add_argument("--timeout", type=float, default=30.0)
    args = parser.parse_args()
    import os
    participant = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    {"receive": receive, "publish": publish, "clock": clock, "discovery": discovery, "rates": rates,
     "grid-check": grid_check, "arrivals": arrivals, "feet": feet}[args.command](args, participant)


if __name__ == "__main__":
    main()
