"""A second, independent runner of Acrobotics models, written from
policy_models/FORMAT.md and the model's metadata alone: it rebuilds every
observation of a lock-step bag from the recorded sensor sets, runs the model
in onnxruntime, turns the actions into targets and compares them with the
targets the policy node published in the same run (stamped with the sensor
set they answer). Messages are decoded by mcap-ros2-support from the bag's
own schemas.

  python reference_policy.py BAG MODEL --command 0.5 [--variant V]

--variant breaks one convention on purpose (no_clip, newest_first,
contacts_permuted, heights_transposed), to show that the comparison notices.
Prints JSON: compared sets, worst difference, the layout's masked blocks.
"""

import argparse
import json
import math

import numpy as np
import onnx
import onnxruntime
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

SENSORS = ["/joint_states", "/imu", "/odometry", "/foot_contacts", "/elevation_map"]
SUPPORTED = {
    "action": "clip-scale-offset-v1",
    "previous_action": "clipped-raw-v1",
    "history": "oldest-first-repeat-first-v1",
    "height_scan": "yaw-frame-forward-major-v1",
    "height_value": "base-minus-offset-minus-ground-v1",
    "heading": "next-two-goals-v1",
    "roll_pitch": "zyx-euler-v1",
    "base_velocity_frame": "base-v1",
    "foot_contacts": "any-terrain-contact-v1",
    "joint_positions": "offset-from-default-v1",
    "elevation_map": "grid-map-bilinear-v1",
}


def contract(path):
    meta = {p.key: p.value for p in onnx.load(path).metadata_props}
    c = {
        "layout": json.loads(meta["acrobotics.observation_layout"]),
        "joints": json.loads(meta["acrobotics.joint_names"]),
        "default": np.array(json.loads(meta["acrobotics.default_joint_positions"])),
        "scale": float(meta["acrobotics.action_scale"]),
        "clip": float(meta["acrobotics.action_clip"]),
        "limits": np.array(json.loads(meta["acrobotics.joint_limits"])),
        "effort": np.array(json.loads(meta["acrobotics.effort_limits"])),
        "kp": float(meta["acrobotics.kp"]),
        "kd": float(meta["acrobotics.kd"]),
        "feet": json.loads(meta["acrobotics.foot_names"]),
        "conventions": json.loads(meta["acrobotics.conventions"]),
    }
    assert meta["acrobotics.format_version"] == "2", meta["acrobotics.format_version"]
    for name, version in c["conventions"].items():
        assert SUPPORTED.get(name) == version, f"convention {name} {version} is not implemented here"
    c["blocks"] = {b["name"]: b for b in c["layout"]["blocks"]}
    return c


def euler(q):
    x, y, z, w = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def wrap(a):
    a = (a + math.pi) % (2 * math.pi) - math.pi
    return a + 2 * math.pi if a <= -math.pi else a


class Grid:
    """The GridMap's elevation layer: column-major storage, cell (row, col)
    centred at (cx + Lx/2 - (row + 0.5) res, cy + Ly/2 - (col + 0.5) res);
    bilinear between centres, NaN cells left out with the weights
    renormalised, outside the map unknown."""

    def __init__(self, m):
        layer = list(m.layers).index("elevation")
        array = m.data[layer]
        cols, rows = array.layout.dim[0].size, array.layout.dim[1].size
        stored = np.array(array.data, dtype=np.float32).reshape(cols, rows)
        outer, inner = m.outer_start_index % rows, m.inner_start_index % cols
        self.cells = np.roll(np.roll(stored, -inner, axis=0), -outer, axis=1)  # [col][row]
        self.rows, self.cols, self.res = rows, cols, m.info.resolution
        self.cx, self.cy = m.info.pose.position.x, m.info.pose.position.y

    def height(self, x, y):
        row = (self.cx + self.rows * self.res / 2 - x) / self.res - 0.5
        col = (self.cy + self.cols * self.res / 2 - y) / self.res - 0.5
        if not (row > -0.5 and col > -0.5 and row < self.rows - 0.5 and col < self.cols - 0.5):
            return None
        r0, c0 = max(0, math.floor(row)), max(0, math.floor(col))
        r1, c1 = min(r0 + 1, self.rows - 1), min(c0 + 1, self.cols - 1)
        fr, fc = min(1.0, max(0.0, row - r0)), min(1.0, max(0.0, col - c0))
        total = weight = 0.0
        for r, c, w in [(r0, c0, (1 - fr) * (1 - fc)), (r1, c0, fr * (1 - fc)), (r0, c1, (1 - fr) * fc), (r1, c1, fr * fc)]:
            v = float(self.cells[c][r])
            if math.isfinite(v) and w > 0:
                total += v * w
                weight += w
        return total / weight if weight > 1e-9 else None


def sensor_sets(path):
    """Complete sets: the five sensor messages stamped at one control
    period's end, in stamp order; and the targets by stamp."""
    by_stamp, targets, goals, states = {}, {}, [], {}
    with open(path, "rb") as f:
        for _, channel, message, decoded in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            if channel.topic == "/course/goals":
                goals = [(p.position.x, p.position.y) for p in decoded.poses]
                continue
            stamp = decoded.header.stamp.sec * 10**9 + decoded.header.stamp.nanosec if hasattr(decoded, "header") else None
            if channel.topic == "/joint_states":
                states[stamp] = decoded
            if channel.topic == "/joint_targets":
                targets[stamp] = decoded
            elif channel.topic in SENSORS and stamp % 20_000_000 == 0:
                by_stamp.setdefault(stamp, {})[channel.topic] = decoded
    sets = [(s, m) for s, m in sorted(by_stamp.items()) if len(m) == len(SENSORS)]
    return sets, targets, goals, states


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("bag")
    parser.add_argument("model")
    parser.add_argument("--command", type=float, required=True)
    parser.add_argument("--variant", default="none")
    args = parser.parse_args()
    c = contract(args.model)
    layout, blocks, variant = c["layout"], c["blocks"], args.variant
    masked = layout.get("masked", [])
    session = onnxruntime.InferenceSession(args.model)
    sets, targets, goals, states = sensor_sets(args.bag)
    torque_compared, torque_worst = 0, 0.0
    history, previous, next_goal = [], np.zeros(12), 0
    compared, worst = 0, 0.0
    feet = list(reversed(c["feet"])) if variant == "contacts_permuted" else c["feet"]

    def put(vector, name, values):
        b = blocks[name]
        vector[b["offset"]:b["offset"] + b["size"]] = np.clip(np.asarray(values, dtype=np.float64) * b["scale"], -layout["clip"], layout["clip"])

    for stamp, m in sets:
        js, imu, odo, fc, grid = (m[t] for t in SENSORS)
        q = np.array([js.position[list(js.name).index(j)] for j in c["joints"]])
        qd = np.array([js.velocity[list(js.name).index(j)] for j in c["joints"]])
        o = imu.orientation
        roll, pitch, yaw = euler((o.x, o.y, o.z, o.w))
        p = odo.pose.pose.position
        base = (p.x, p.y, p.z)
        # Goals: pass every one reached (0.3 m) or, after the first, passed.
        while next_goal < len(goals):
            gx, gy = goals[next_goal]
            reached = math.hypot(gx - base[0], gy - base[1]) < 0.3
            passed = next_goal > 0 and ((gx - goals[next_goal - 1][0]) * (base[0] - gx) + (gy - goals[next_goal - 1][1]) * (base[1] - gy)) > 0
            if not (reached or passed):
                break
            next_goal += 1
        def heading(k):
            if not goals:
                return 0.0
            gx, gy = goals[min(next_goal + k, len(goals) - 1)]
            return wrap(math.atan2(gy - base[1], gx - base[0]) - yaw)
        proprio = np.zeros(51)
        v, w = odo.twist.twist.linear, imu.angular_velocity
        put(proprio, "base_lin_vel", [v.x, v.y, v.z])
        put(proprio, "base_ang_vel", [w.x, w.y, w.z])
        put(proprio, "roll_pitch", [roll, pitch])
        put(proprio, "heading", [heading(0), heading(1)])
        put(proprio, "velocity_command", [args.command])
        put(proprio, "joint_pos", q - c["default"])
        put(proprio, "joint_vel", qd)
        put(proprio, "previous_action", previous)
        put(proprio, "foot_contacts", [1.0 if fc.in_contact[list(fc.names).index(f)] else 0.0 for f in feet])
        for name in masked:
            b = blocks[name]
            if b["offset"] + b["size"] <= 51:
                proprio[b["offset"]:b["offset"] + b["size"]] = 0.0
        proprio = proprio.astype(np.float32)
        obs = np.zeros(layout["size"], dtype=np.float32)
        obs[:51] = proprio
        # The height scan in the yaw frame, forward-major.
        heights = Grid(grid)
        hb = blocks["heights"]
        s, cy = math.sin(yaw), math.cos(yaw)
        for k in range(hb["size"]):
            i, j = (k % 34, k // 34) if variant == "heights_transposed" else (k // 31, k % 31)
            x, y = -0.3 + 1.6 * i / 33, 0.5 - 1.0 * j / 30
            g = heights.height(base[0] + cy * x - s * y, base[1] + s * x + cy * y)
            value = 0.0 if g is None else min(layout["height_clip"], max(-layout["height_clip"], base[2] - layout["height_offset"] - g)) * hb["scale"]
            obs[hb["offset"] + k] = value
        # History: the 10 previous vectors, oldest first; all the current one at the start.
        if not history:
            history = [proprio.copy() for _ in range(10)]
        rb = blocks["history"]
        ordered = list(reversed(history)) if variant == "newest_first" else history
        obs[rb["offset"]:rb["offset"] + rb["size"]] = np.concatenate(ordered)
        history = history[1:] + [proprio.copy()]
        for name in masked:
            b = blocks[name]
            obs[b["offset"]:b["offset"] + b["size"]] = 0.0
        raw = session.run(None, {"obs": obs[None, :]})[0][0].astype(np.float64)
        action = raw if variant == "no_clip" else np.clip(raw, -c["clip"], c["clip"])
        previous = action
        target = np.clip(c["default"] + c["scale"] * action, c["limits"][:, 0], c["limits"][:, 1])
        if stamp in targets:
            t = targets[stamp]
            published = np.array([t.position[list(t.name).index(j)] for j in c["joints"]])
            worst = max(worst, float(np.max(np.abs(published - target))))
            compared += 1
            # The action path on to the torque: the published target held for
            # the period's four 5 ms physics steps, each step's PD from the
            # state before it; the sim reports the torque it applied as effort.
            for k in range(1, 5):
                before, after = states.get(stamp + (k - 1) * 5_000_000), states.get(stamp + k * 5_000_000)
                if before is None or after is None:
                    continue
                q0 = np.array([before.position[list(before.name).index(j)] for j in c["joints"]])
                qd0 = np.array([before.velocity[list(before.name).index(j)] for j in c["joints"]])
                applied = np.array([after.effort[list(after.name).index(j)] for j in c["joints"]])
                tau = np.clip(c["kp"] * (published - q0) - c["kd"] * qd0, -c["effort"], c["effort"])
                torque_worst = max(torque_worst, float(np.max(np.abs(applied - tau))))
                torque_compared += 1
    print(json.dumps({"sets": len(sets), "compared": compared, "worst": worst, "torque_compared": torque_compared, "torque_worst": torque_worst, "masked": masked, "goals": len(goals)}))


if __name__ == "__main__":
    main()
