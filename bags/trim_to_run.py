"""Cuts a lock-step recording of a course run to the run itself.

In the demo's launch the policy drives the sim for a few seconds before the
course node resets it and the scored run begins. In that lead-in the
course's latched goals reach the policy at a sensor set that the recorder
cannot know (the recorder and the policy receive them a set or two apart),
so a replay of the lead-in does not give the recorded targets, while
everything from the sim's restart on does (the policy restarts its history
when the odometry's stamp goes back). This keeps the latched topics
(robot description, course goals) and everything from the restart's first
sensor message on, record for record: the same schemas, channels (with
their QoS metadata), log and publish times, in rosbag2's `ros2` profile.

    python bags/trim_to_run.py IN.mcap OUT.mcap
"""

import sys

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory

SENSORS = ["/joint_states", "/imu", "/odometry", "/foot_contacts", "/elevation_map"]
LATCHED = ["/robot_description", "/course/goals"]


def stamp_ns(message):
    return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec


def restart_log_time(path):
    """The log time of the first sensor message after the sim's last restart."""
    last_stamp, first_after = {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=SENSORS, log_time_order=True):
            stamp = stamp_ns(decoded)
            before = last_stamp.get(channel.topic)
            if before is not None and stamp < before:
                first_after[channel.topic] = message.log_time  # a later restart replaces an earlier one
            last_stamp[channel.topic] = stamp
    if len(first_after) < len(SENSORS):
        sys.exit(f"{path}: no sim restart on every sensor topic ({sorted(first_after)}); nothing to cut")
    return min(first_after.values())


def main(source, target):
    cut = restart_log_time(source)
    kept = dropped = 0
    with open(source, "rb") as f, open(target, "wb") as out:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        writer = Writer(out, compression=CompressionType.ZSTD)
        writer.start(profile=header.profile, library=header.library)
        schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        channel_ids = {
            cid: writer.register_channel(c.topic, c.message_encoding, schema_ids[c.schema_id], dict(c.metadata)) for cid, c in summary.channels.items()
        }
        for _, channel, message in reader.iter_messages(log_time_order=True):
            if message.log_time >= cut or channel.topic in LATCHED:
                writer.add_message(channel_ids[message.channel_id], message.log_time, message.data, message.publish_time, message.sequence)
                kept += 1
            else:
                dropped += 1
        writer.finish()
    print(f"{target}: kept {kept} messages from the sim's restart on (and the latched topics), dropped {dropped} of the lead-in")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
