"""Writes the fuzz corpus's seeds from the repository's real inputs:
every launch config and course file, real CDR samples of each type in the
shipped bag, small MCAP bags (plain, zstd and lz4 chunks, unchunked), and
policy models (the shipped one, a metadata-only one, truncations).
Run from the repository root with the set-up's Python:
    .venv/bin/python fuzz/make_seeds.py
The fuzzers add what they find to the same folders."""
import io, pathlib, shutil
from mcap.reader import make_reader
from mcap.writer import Writer, CompressionType
import onnx

root = pathlib.Path(__file__).resolve().parent.parent
corpus = root / "fuzz" / "corpus"

def put(target, name, data):
    folder = corpus / target
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_bytes(data)

for path in sorted((root / "launch_configs").glob("*.toml")):
    put("launch_file", "seed_" + path.name, path.read_bytes())
for path in sorted((root / "launch_configs" / "courses").glob("*.toml")):
    put("course_file", "seed_" + path.name, path.read_bytes())

# One real sample of each type in the shipped bag, named for the cdr target,
# and the first messages of each channel for small bags.
samples = {}
with open(root / "bags" / "barkour_lockstep.mcap", "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages():
        if schema.name not in samples:
            samples[schema.name] = (schema, channel, message)
for name, (schema, channel, message) in sorted(samples.items()):
    if len(message.data) <= 8192:
        put("cdr", "seed_" + name.replace("/", "_"), name.encode() + b"\0" + message.data)

def bag(compression, chunked):
    out = io.BytesIO()
    w = Writer(out, compression=compression, use_chunking=chunked, chunk_size=2048)
    w.start("ros2", "acrobotics-fuzz-seed")
    for k, (name, (schema, channel, message)) in enumerate(sorted(samples.items())):
        if len(message.data) > 4096:
            continue
        sid = w.register_schema(schema.name, schema.encoding, schema.data)
        cid = w.register_channel(channel.topic, channel.message_encoding, sid, channel.metadata)
        for i in range(2):
            w.add_message(cid, log_time=1000 * (k * 2 + i), data=message.data, publish_time=1000 * (k * 2 + i), sequence=i)
    w.finish()
    return out.getvalue()

put("mcap_bag", "seed_plain.mcap", bag(CompressionType.NONE, True))
put("mcap_bag", "seed_zstd.mcap", bag(CompressionType.ZSTD, True))
put("mcap_bag", "seed_lz4.mcap", bag(CompressionType.LZ4, True))
put("mcap_bag", "seed_unchunked.mcap", bag(CompressionType.NONE, False))
put("mcap_bag", "seed_talker_rosbag2.mcap", (root / "tests" / "fixtures" / "rosbag2" / "talker.mcap").read_bytes())

model = (root / "policy_models" / "stand_still.onnx").read_bytes()
put("onnx_model", "seed_stand_still.onnx", model)
put("onnx_model", "seed_stand_still_first_4k.onnx", model[:4096])
meta_only = onnx.load_from_string(model)
del meta_only.graph.initializer[:]
put("onnx_model", "seed_metadata_only.onnx", meta_only.SerializeToString())
print("seeds:", {t.name: len(list(t.iterdir())) for t in sorted(corpus.iterdir())})
