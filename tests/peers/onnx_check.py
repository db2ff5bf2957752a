"""Independent checks of an exported policy: onnx's full checker, Python
onnxruntime, and a numpy forward pass computed from the model's own
initializers by the network definition (SPEC section 5 / acro_model).

  python onnx_check.py MODEL.onnx OBS.csv   -> JSON on stdout
"""

import json
import sys

import numpy as np
import onnx
import onnxruntime
from onnx import numpy_helper


def elu(x):
    return np.where(x > 0, x, np.expm1(np.minimum(x, 0)))


def conv2d(x, w, b, stride):
    # x [n, c, h, w], w [o, c, kh, kw]
    n, c, h, wd = x.shape
    o, _, kh, kw = w.shape
    oh, ow = (h - kh) // stride + 1, (wd - kw) // stride + 1
    out = np.zeros((n, o, oh, ow), dtype=np.float64)
    for i in range(oh):
        for j in range(ow):
            patch = x[:, :, i * stride:i * stride + kh, j * stride:j * stride + kw]
            out[:, :, i, j] = np.tensordot(patch, w, axes=([1, 2, 3], [1, 2, 3]))
    return out + b[None, :, None, None]


def conv1d(x, w, b, stride):
    n, c, t = x.shape
    o, _, k = w.shape
    ot = (t - k) // stride + 1
    out = np.zeros((n, o, ot), dtype=np.float64)
    for i in range(ot):
        out[:, :, i] = np.tensordot(x[:, :, i * stride:i * stride + k], w, axes=([1, 2], [1, 2]))
    return out + b[None, :, None]


def forward(weights, obs, layout):
    blocks = {b["name"]: b for b in layout["blocks"]}
    hb, rb = blocks["heights"], blocks["history"]
    w = {k: v.astype(np.float64) for k, v in weights.items()}
    obs = obs.astype(np.float64)
    proprio = obs[:, :hb["offset"]]
    heights = obs[:, hb["offset"]:hb["offset"] + hb["size"]].reshape(-1, 1, 34, 31)
    x = elu(conv2d(heights, w["heights.conv1.weight"], w["heights.conv1.bias"], 2))
    x = elu(conv2d(x, w["heights.conv2.weight"], w["heights.conv2.bias"], 2))
    x = x.reshape(x.shape[0], -1)
    hf = elu(x @ w["heights.linear.weight"].T + w["heights.linear.bias"])
    hist = obs[:, rb["offset"]:rb["offset"] + rb["size"]].reshape(-1, 10, 51)
    steps = elu(hist @ w["history.step.weight_t"] + w["history.step.bias"])
    y = elu(conv1d(steps.transpose(0, 2, 1), w["history.conv.weight"], w["history.conv.bias"], 2))
    y = y.reshape(y.shape[0], -1)
    rf = elu(y @ w["history.linear.weight"].T + w["history.linear.bias"])
    z = np.concatenate([proprio, hf, rf], axis=1)
    for layer in range(3):
        z = elu(z @ w[f"mlp.{layer}.weight"].T + w[f"mlp.{layer}.bias"])
    return z @ w["mlp.3.weight"].T + w["mlp.3.bias"]


def main():
    path, obs_path = sys.argv[1], sys.argv[2]
    model = onnx.load(path)
    onnx.checker.check_model(model, full_check=True)
    metadata = {p.key: p.value for p in model.metadata_props}
    layout = json.loads(metadata["acrobotics.observation_layout"])
    weights = {t.name: numpy_helper.to_array(t) for t in model.graph.initializer}
    obs = np.loadtxt(obs_path, delimiter=",", dtype=np.float32, ndmin=2)
    session = onnxruntime.InferenceSession(path, providers=["CPUExecutionProvider"])
    (ort_out,) = session.run(["actions"], {"obs": obs})
    numpy_out = forward(weights, obs, layout)
    print(json.dumps({
        "checker": "ok",
        "inputs": [(i.name, i.shape) for i in session.get_inputs()],
        "outputs": [(o.name, o.shape) for o in session.get_outputs()],
        "metadata_keys": sorted(metadata),
        "onnxruntime": ort_out.tolist(),
        "numpy": numpy_out.tolist(),
    }))


if __name__ == "__main__":
    main()
