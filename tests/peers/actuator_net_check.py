"""The ANYdrive actuator network as ONNX (onnxruntime) against the
TorchScript file it was converted from (torch), on recorded joint inputs:
the sample bag's 200 Hz joint states and 50 Hz targets, fed as legged_gym's
`Anymal._compute_torques` feeds the network (target − position, velocity),
with the hidden and cell states carried step to step, all 12 joints in one
batch and one joint at a time.

    python actuator_net_check.py BAG ONNX TORCHSCRIPT [OURS.csv]  -> one JSON line

OURS.csv: another runner's torques for the same inputs, a row of 12 per
joint state, compared with torch's too.
"""

import json
import sys

import numpy as np
import onnxruntime
import torch
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

JOINTS = ["LF_HAA", "LF_HFE", "LF_KFE", "RF_HAA", "RF_HFE", "RF_KFE", "LH_HAA", "LH_HFE", "LH_KFE", "RH_HAA", "RH_HFE", "RH_KFE"]


def recorded_inputs(bag):
    """[steps, 12, 2]: for each joint state, the latest target minus the position, and the velocity."""
    target, rows = None, []
    with open(bag, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, m in reader.iter_decoded_messages(topics=["/joint_states", "/joint_targets"], log_time_order=True):
            order = [list(m.name).index(j) for j in JOINTS]
            if channel.topic == "/joint_targets":
                target = np.array([m.position[i] for i in order])
            elif target is not None:
                q = np.array([m.position[i] for i in order])
                qd = np.array([m.velocity[i] for i in order])
                rows.append(np.stack([target - q, qd], axis=1))
    return np.array(rows, dtype=np.float32)


def run_torch(module, inputs):
    joints = inputs.shape[1]
    h = c = torch.zeros(2, joints, 8)
    out, states = [], []
    with torch.inference_mode():
        for x in inputs:
            tau, (h, c) = module(torch.from_numpy(x).reshape(joints, 1, 2), (h, c))
            out.append(tau.reshape(-1).numpy().copy())
            states.append(np.concatenate([h.numpy().ravel(), c.numpy().ravel()]))
    return np.array(out), np.array(states)


def run_onnx(session, inputs):
    joints = inputs.shape[1]
    h = c = np.zeros((2, joints, 8), dtype=np.float32)
    out, states = [], []
    for x in inputs:
        tau, h, c = session.run(None, {"x": x.reshape(joints, 1, 2), "h0": h, "c0": c})
        out.append(tau.reshape(-1))
        states.append(np.concatenate([h.ravel(), c.ravel()]))
    return np.array(out), np.array(states)


def main(bag, onnx_path, torchscript_path, ours_path=None):
    inputs = recorded_inputs(bag)
    module = torch.jit.load(torchscript_path)
    session = onnxruntime.InferenceSession(onnx_path, providers=["CPUExecutionProvider"])
    tau_t, st_t = run_torch(module, inputs)
    tau_o, st_o = run_onnx(session, inputs)
    # One joint alone (a batch of one) gives that joint's torques of the batch of twelve.
    one_t, _ = run_torch(module, inputs[:, 4:5, :])
    one_o, _ = run_onnx(session, inputs[:, 4:5, :])
    extra = {}
    if ours_path is not None:
        ours = np.loadtxt(ours_path, delimiter=",", ndmin=2)
        extra["ours_steps"] = int(ours.shape[0])
        if ours.shape == tau_t.shape:
            extra["worst_ours"] = float(np.abs(ours - tau_t).max())
            extra["worst_ours_relative"] = float((np.abs(ours - tau_t) / np.maximum(np.abs(tau_t), 1.0)).max())
    print(
        json.dumps(
            extra
            | {
                "steps": int(inputs.shape[0]),
                "joints": int(inputs.shape[1]),
                "worst_torque": float(np.abs(tau_t - tau_o).max()),
                # Relative to the torque (at least 1 N·m): float32 resolves 80 N·m to 7.6e-6.
                "worst_torque_relative": float((np.abs(tau_t - tau_o) / np.maximum(np.abs(tau_t), 1.0)).max()),
                "worst_state": float(np.abs(st_t - st_o).max()),
                "worst_single_joint": float(max(np.abs(one_t - one_o).max(), np.abs(one_o[:, 0] - tau_o[:, 4]).max())),
                "largest_torque": float(np.abs(tau_t).max()),
                "largest_position_error": float(np.abs(inputs[:, :, 0]).max()),
            }
        )
    )


if __name__ == "__main__":
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__)
    main(*sys.argv[1:])
