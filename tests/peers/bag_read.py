"""Independent bag reader for the tests: every message of an MCAP file is
decoded by mcap-ros2-support (from the file's own ros2msg schemas) and, for
standard types, by rosbags (from its own ROS 2 Jazzy definitions); the two
are compared. Prints JSON: profile, channels, per-topic counts and
agreement, and the messages of the topics given with --dump.

  python bag_read.py FILE.mcap [--dump /probe]
"""

import json
import math
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys import Stores, get_typestore


def plain(value):
    if hasattr(value, "__slots__"):
        return {k: plain(getattr(value, k)) for k in value.__slots__}
    if hasattr(value, "__dataclass_fields__"):
        return {k: plain(getattr(value, k)) for k in value.__dataclass_fields__ if not k.startswith("__")}
    if hasattr(value, "tolist"):
        return plain(value.tolist())
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    return value


def main():
    import argparse
    parser = argparse.ArgumentParser()
    parser.add_argument("file")
    parser.add_argument("--dump", action="append", default=[])
    args = parser.parse_args()
    store = get_typestore(Stores.ROS2_JAZZY)
    out = {"profile": None, "channels": {}, "counts": {}, "compared": {}, "mismatches": [], "dumped": {}}
    with open(args.file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        out["profile"] = reader.get_header().profile
        summary = reader.get_summary()
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            out["channels"][channel.topic] = {"encoding": channel.message_encoding, "schema": schema.name,
                                              "schema_encoding": schema.encoding, "metadata": dict(channel.metadata)}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            topic = channel.topic
            out["counts"][topic] = out["counts"].get(topic, 0) + 1
            ours = plain(decoded)
            theirs = plain(store.deserialize_cdr(message.data, schema.name)) if schema.name in store.fielddefs else None
            if theirs is not None:
                out["compared"][topic] = out["compared"].get(topic, 0) + 1
                if ours != theirs and len(out["mismatches"]) < 5:
                    out["mismatches"].append({"topic": topic, "mcap_ros2": ours, "rosbags": theirs})
            if topic in args.dump:
                out["dumped"].setdefault(topic, []).append({"log_time": message.log_time, "publish_time": message.publish_time,
                                                            "mcap_ros2": ours, "rosbags": theirs})
    print(json.dumps(out))


if __name__ == "__main__":
    main()
