"""Writes a ros2 MCAP bag with rosbags (an independent writer): JointState
messages 50 ms apart, message k with position [k, -k] and stamp k·0.05 s.

  python rosbags_write.py BAG_DIR COUNT
"""

import sys

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

store = get_typestore(Stores.ROS2_JAZZY)
JointState = store.types["sensor_msgs/msg/JointState"]
Header = store.types["std_msgs/msg/Header"]
Time = store.types["builtin_interfaces/msg/Time"]

path, count = sys.argv[1], int(sys.argv[2])
start = 1_700_000_000_000_000_000
with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
    connection = writer.add_connection("/joint_states", JointState.__msgtype__, typestore=store)
    for k in range(count):
        ns = k * 50_000_000
        message = JointState(
            header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="base"),
            name=["LF_HAA", "LF_HFE"],
            position=np.array([float(k), -float(k)]),
            velocity=np.array([], dtype=np.float64),
            effort=np.array([], dtype=np.float64),
        )
        writer.write(connection, start + ns, store.serialize_cdr(message, JointState.__msgtype__))
