"""MuJoCo baseline for the physics benchmark: microseconds per step of
ANYmal C (MuJoCo Menagerie model without meshes) standing under position
control at dt = 0.005 s, one thread. Prints one JSON object.

  python mujoco_step.py SCENE_XML [--steps N]
"""

import argparse
import json
import time

import mujoco
import numpy as np

parser = argparse.ArgumentParser()
parser.add_argument("scene")
parser.add_argument("--steps", type=int, default=20000)
args = parser.parse_args()

model = mujoco.MjModel.from_xml_path(args.scene)
model.opt.timestep = 0.005
data = mujoco.MjData(model)
default_pose = np.array([0.0, 0.4, -0.8, 0.0, 0.4, -0.8, 0.0, -0.4, 0.8, 0.0, -0.4, 0.8])
data.qpos[2] = 0.6
data.qpos[7:19] = default_pose
data.ctrl[:] = default_pose
for _ in range(400):  # settle
    mujoco.mj_step(model, data)
samples = []
for _ in range(args.steps // 1000):
    start = time.perf_counter()
    for _ in range(1000):
        mujoco.mj_step(model, data)
    samples.append((time.perf_counter() - start) / 1000 * 1e6)
samples.sort()
print(json.dumps({"median_us": samples[len(samples) // 2], "p99_us": samples[int(0.99 * (len(samples) - 1))],
                  "base_height": float(data.qpos[2]), "mujoco": mujoco.__version__}))
