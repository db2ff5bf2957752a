"""Real ROS 2 (rclpy on Fast DDS, Kilted wheels) as a peer of our nodes.

  graph  --seconds S: after S s of discovery, the graph as ROS 2 tools show
         it (ros2 topic list -t, ros2 node list, ros2 topic info -v: types,
         nodes, QoS, type hashes, enclaves) as JSON; rclpy subscribes to
         /joint_states itself, so its own type hash is in it too.
  goals  --seconds S: a /course/goals publisher with ROS 2's default QoS
         (volatile): how many readers it matched, and incompatible-QoS events.
  rosout --seconds S: the /rosout records (transient local, as rcl keeps
         them) as [{name, level, msg}].
  hold   --seconds S: a /joint_targets publisher (default QoS) that only
         exists for S s, for the graph tools to find.
  params --nodes /a,/b --set NAME: for each node, what `ros2 param list`,
         `get`, `describe` and `set` show, through rclpy's parameter client
         (the four rcl_interfaces services). The set writes the value the node
         already has (so a node that accepts it changes nothing).
  lockstep --seconds S --speed V: runs a lock-step sim + policy from rclpy
         alone: commands V m/s on /cmd_vel, restarts the run on /sim/reset,
         and records /odometry (sim time, x, height) and /joint_targets for
         S s of sim time after the reset, as JSON.
  drive  --seconds S: publishes /joint_targets (a knee bend) at 50 Hz with
         ROS 2's default QoS and records /joint_states (sensor-data QoS):
         rate, names, and the knee's position before and after, as JSON.
"""

import argparse
import json
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState


def spin_for(node, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)


def graph(node, seconds):
    # rclpy's own endpoint of a type we publish, to compare type hashes with.
    node.create_subscription(JointState, "/joint_states", lambda m: None, qos_profile_sensor_data)
    spin_for(node, seconds)
    topics = {name: types for name, types in node.get_topic_names_and_types()}
    endpoints = {}
    for name in topics:
        endpoints[name] = {
            "publishers": [{"node": i.node_name, "namespace": i.node_namespace, "type": i.topic_type, "reliability": int(i.qos_profile.reliability), "durability": int(i.qos_profile.durability), "hash": str(i.topic_type_hash)} for i in node.get_publishers_info_by_topic(name)],
            "subscriptions": [{"node": i.node_name, "namespace": i.node_namespace, "type": i.topic_type, "hash": str(i.topic_type_hash)} for i in node.get_subscriptions_info_by_topic(name)],
        }
    # Service endpoints by their DDS topics (rq/<node>/<service>Request, rr/...Reply).
    services = {}
    for name, _ in node.get_topic_names_and_types(no_demangle=True):
        if name.startswith(("rq/", "rr/")):
            infos = node.get_subscriptions_info_by_topic(name, no_mangle=True) + node.get_publishers_info_by_topic(name, no_mangle=True)
            services[name] = [{"node": i.node_name, "type": i.topic_type, "hash": str(i.topic_type_hash)} for i in infos]
    nodes = [[n, ns] for n, ns in node.get_node_names_and_namespaces()]
    enclaves = {n: enclave for n, _, enclave in node.get_node_names_and_namespaces_with_enclaves()}
    return {"topics": topics, "endpoints": endpoints, "services": services, "nodes": nodes, "enclaves": enclaves}


def names(node, seconds, topic, expected):
    # Polls the graph every 0.5 ms: which node the first sighting of the
    # topic's publisher names, and how long until it names `expected`.
    first = named = None
    end = time.monotonic() + seconds
    while time.monotonic() < end and named is None:
        rclpy.spin_once(node, timeout_sec=0.0005)
        infos = node.get_publishers_info_by_topic(topic)
        now = time.monotonic()
        if infos and first is None:
            first, first_node = now, infos[0].node_name
        if infos and infos[0].node_name == expected:
            named = now
    return {"first_node": first_node if first else None, "window_ms": (named - first) * 1000 if named else None}


def drive(node, seconds, names, knee, bend):
    states = []
    node.create_subscription(JointState, "/joint_states", lambda m: states.append((time.monotonic(), list(m.name), list(m.position))), qos_profile_sensor_data)
    targets = node.create_publisher(JointState, "/joint_targets", 10)
    spin_for(node, 2.0)
    before = states[-1][2] if states else None
    start = time.monotonic()
    k = names.index(knee)
    while time.monotonic() - start < seconds:
        msg = JointState()
        msg.name = names
        msg.position = [float(v) for v in bend]
        targets.publish(msg)
        spin_for(node, 0.02)
    window = [s for s in states if s[0] >= start]
    rate = (len(window) - 1) / (window[-1][0] - window[0][0]) if len(window) > 1 else 0.0
    return {"received": len(states), "rate": rate, "names": states[-1][1] if states else None, "knee_before": before[k] if before else None, "knee_after": states[-1][2][k] if states else None}


def goals(node, seconds):
    from geometry_msgs.msg import Pose, PoseArray
    from rclpy.event_handler import PublisherEventCallbacks
    incompatible = []
    publisher = node.create_publisher(PoseArray, "/course/goals", 10, event_callbacks=PublisherEventCallbacks(incompatible_qos=lambda e: incompatible.append(e.total_count)))
    spin_for(node, seconds)
    msg = PoseArray()
    msg.header.frame_id = "odom"
    for x in (4.0, 6.0):
        pose = Pose()
        pose.position.x = x
        msg.poses.append(pose)
    publisher.publish(msg)
    spin_for(node, 0.5)
    readers = [{"node": i.node_name, "durability": int(i.qos_profile.durability)} for i in node.get_subscriptions_info_by_topic("/course/goals")]
    return {"matched": publisher.get_subscription_count(), "incompatible_events": len(incompatible), "readers": readers}


def rosout(node, seconds):
    from rcl_interfaces.msg import Log
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    lines = []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(Log, "/rosout", lambda m: lines.append({"name": m.name, "level": int(m.level), "msg": m.msg, "line": int(m.line)}), qos)
    spin_for(node, seconds)
    return [line for line in lines if line["name"] != "rclpy_peer"]


def params(node, nodes, set_name):
    from rclpy.parameter import Parameter, parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient

    def wait(future, what):
        rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
        if not future.done():
            raise SystemExit(f"{what} did not answer within 10 s")
        return future.result()

    out = {}
    for name in nodes:
        client = AsyncParameterClient(node, name)
        if not client.wait_for_services(timeout_sec=20.0):
            out[name] = {"error": "parameter services not found"}
            continue
        names = list(wait(client.list_parameters(), f"{name}/list_parameters").result.names)
        # Every name in one request, as `ros2 param dump` asks: the replies
        # are fragmented (DATA_FRAG with the related sample identity inline).
        values = wait(client.get_parameters(names), f"{name}/get_parameters").values
        descriptors = wait(client.describe_parameters(names), f"{name}/describe_parameters").descriptors
        got = {n: parameter_value_to_python(v) for n, v in zip(names, values)}
        types = {d.name: int(d.type) for d in descriptors}
        result = {"names": names, "values": got, "types": types}
        if set_name in got:
            answer = wait(client.set_parameters([Parameter(set_name, value=got[set_name])]), f"{name}/set_parameters").results[0]
            result["set"] = {"name": set_name, "successful": answer.successful, "reason": answer.reason}
        out[name] = result
    return out


def lockstep(node, seconds, speed):
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from std_msgs.msg import String
    odometry, targets = [], []
    stamp = lambda h: h.stamp.sec + h.stamp.nanosec * 1e-9
    node.create_subscription(Odometry, "/odometry", lambda m: odometry.append((stamp(m.header), m.pose.pose.position.x, m.pose.pose.position.z)), qos_profile_sensor_data)
    node.create_subscription(JointState, "/joint_targets", lambda m: targets.append(stamp(m.header)), 100)
    cmd_vel = node.create_publisher(Twist, "/cmd_vel", 10)
    reset = node.create_publisher(String, "/sim/reset", 10)
    # Until both of our nodes match: the command first, then the restart.
    deadline = time.monotonic() + 30
    while (cmd_vel.get_subscription_count() == 0 or reset.get_subscription_count() == 0) and time.monotonic() < deadline:
        spin_for(node, 0.1)
    command = Twist()
    command.linear.x = speed
    for _ in range(5):
        cmd_vel.publish(command)
        spin_for(node, 0.1)
    reset.publish(String(data="7"))
    reset_wall = time.monotonic()
    # The run restarts at sim time 0: keep what comes after the time went back.
    deadline = time.monotonic() + 120
    since_reset = []
    while time.monotonic() < deadline:
        spin_for(node, 0.1)
        cmd_vel.publish(command)
        back = [i for i in range(1, len(odometry)) if odometry[i][0] < odometry[i - 1][0]]
        if back:
            since_reset = odometry[back[-1]:]
            if since_reset[-1][0] >= seconds:
                break
    # The targets likewise: those after their stamps went back, up to the last odometry kept.
    back = [i for i in range(1, len(targets)) if targets[i] < targets[i - 1]]
    run_targets = [t for t in targets[back[-1] if back else 0:] if since_reset and t <= since_reset[-1][0]]
    return {"odometry": since_reset, "targets": run_targets, "wall_s": time.monotonic() - reset_wall,
            "cmd_vel_readers": cmd_vel.get_subscription_count(), "reset_readers": reset.get_subscription_count()}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("command", choices=["graph", "drive", "goals", "rosout", "hold", "params", "lockstep", "names"])
    p.add_argument("--speed", type=float, default=0.4)
    p.add_argument("--nodes", default="")
    p.add_argument("--set", default="")
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--names", default="")
    p.add_argument("--topic", default="")
    p.add_argument("--node", default="")
    p.add_argument("--knee", default="")
    p.add_argument("--bend", default="")
    a = p.parse_args()
    rclpy.init()
    node = Node("rclpy_peer")
    try:
        if a.command == "graph":
            out = graph(node, a.seconds)
        elif a.command == "goals":
            out = goals(node, a.seconds)
        elif a.command == "lockstep":
            out = lockstep(node, a.seconds, a.speed)
        elif a.command == "params":
            out = params(node, a.nodes.split(","), a.set)
        elif a.command == "names":
            out = names(node, a.seconds, a.topic, a.node)
        elif a.command == "rosout":
            out = rosout(node, a.seconds)
        elif a.command == "hold":
            node.create_publisher(JointState, "/joint_targets", 10)
            spin_for(node, a.seconds)
            out = {"held": a.seconds}
        else:
            out = drive(node, a.seconds, a.names.split(","), a.knee, [float(v) for v in a.bend.split(",")])
        print(json.dumps(out))
    finally:
        node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
