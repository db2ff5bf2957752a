"""Independent CDR reference for the conformance test: rosbags' type system.

`generate` reads our message definitions (written by the Rust test), checks
that every standard type's .msg text means what rosbags' own definition
means, registers our project types from their .msg text, and writes a corpus
of random messages (edge cases first) as values plus the CDR bytes rosbags
serialises them to. The Rust test then decodes rosbags' bytes and compares
with the values, and encodes the values and compares with rosbags' bytes.
"""

import argparse
import random
import sys

import numpy as np
import yaml
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Nodetype

NUMPY_TYPES = {
    "bool": np.bool_, "int8": np.int8, "uint8": np.uint8, "byte": np.uint8, "char": np.uint8,
    "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32,
    "int64": np.int64, "uint64": np.uint64, "float32": np.float32, "float64": np.float64,
}
SPECIAL_FLOATS = [float("nan"), float("inf"), float("-inf"), -0.0, 5e-324, 1.7976931348623157e308]
SPECIAL_FLOATS32 = [float("nan"), float("inf"), float("-inf"), -0.0, 1e-45, 3.4028234663852886e38]
STRINGS = ["", "LF_HAA", "höhe 高さ", "odom", "a b\tc", "🦿"]


def random_base(rng, name, case):
    if name == "bool":
        return bool(rng.getrandbits(1)) if case else False
    if name == "string":
        if case == 0:
            return ""
        if case == 1:
            return "höhe 高さ 🦿 ümlaut"
        return rng.choice(STRINGS) + "".join(rng.choice("abcxyz_/0") for _ in range(rng.randint(0, 12)))
    if name in ("float32", "float64"):
        if case == 0:
            return 0.0
        specials = SPECIAL_FLOATS32 if name == "float32" else SPECIAL_FLOATS
        value = rng.choice(specials) if case == 1 or rng.random() < 0.1 else rng.uniform(-1e3, 1e3)
        return float(np.float32(value)) if name == "float32" else value
    info = np.iinfo(NUMPY_TYPES[name])
    if case == 0:
        return 0
    if case == 1:
        return int(rng.choice([info.min, info.max]))
    return rng.randint(int(info.min), int(info.max))


def random_value(ts, rng, desc, case):
    kind, detail = desc
    if kind == Nodetype.BASE:
        return random_base(rng, detail[0], case)
    if kind == Nodetype.NAME:
        return random_message(ts, rng, detail, case)
    inner, bound = detail
    if kind == Nodetype.ARRAY:
        length = bound
    else:
        length = 0 if case == 0 else (3 if case == 1 else rng.randint(0, 4))
        if bound:
            length = min(length, bound)
    items = [random_value(ts, rng, inner, case) for _ in range(length)]
    if inner[0] == Nodetype.BASE and inner[1][0] != "string":
        return np.array(items, dtype=NUMPY_TYPES[inner[1][0]])
    return items


def random_message(ts, rng, typename, case):
    _, fields = ts.fielddefs[typename]
    kwargs = {name: random_value(ts, rng, desc, case) for name, desc in fields}
    return ts.types[typename](**kwargs)


def to_plain(ts, value, desc):
    """A message as plain Python values, in field order."""
    kind, detail = desc
    if kind == Nodetype.BASE:
        return value
    if kind == Nodetype.NAME:
        _, fields = ts.fielddefs[detail]
        return {name: to_plain(ts, getattr(value, name), d) for name, d in fields}
    inner, _ = detail
    if isinstance(value, np.ndarray):
        return value.tolist()
    return [to_plain(ts, item, inner) for item in value]


def normalise_fields(ts, fields):
    """Field definitions with type names resolved, for comparing two stores."""
    return [(name, repr(desc)) for name, desc in fields]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--defs", required=True)
    parser.add_argument("--out", required=True)
    parser.add_argument("--per-type", type=int, default=12)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()

    with open(args.defs, encoding="utf-8") as f:
        defs = yaml.safe_load(f)
    reference = get_typestore(Stores.ROS2_JAZZY)
    ours = get_typestore(Stores.EMPTY)
    problems = []
    for d in defs:
        ours.register(get_types_from_msg(d["text"], d["name"]))
    for d in defs:
        name = d["name"]
        if name in reference.fielddefs:
            mine = normalise_fields(ours, ours.fielddefs[name][1])
            theirs = normalise_fields(reference, reference.fielddefs[name][1])
            if mine != theirs:
                problems.append(f"{name}: our .msg text gives {mine}, rosbags has {theirs}")
        elif not name.startswith(("acrobotics_msgs/", "grid_map_msgs/")):
            problems.append(f"{name}: not a ROS 2 Jazzy type known to rosbags (misspelt name?)")
    if problems:
        print("\n".join(problems), file=sys.stderr)
        sys.exit(1)

    # Standard types come from rosbags' own definitions; ours from our text.
    store = reference
    for d in defs:
        if d["name"] not in reference.fielddefs:
            store.register(get_types_from_msg(d["text"], d["name"]))

    rng = random.Random(args.seed)
    corpus = []
    for d in defs:
        name = d["name"]
        for case in range(args.per_type):
            message = random_message(store, rng, name, case)
            cdr = store.serialize_cdr(message, name)
            corpus.append({
                "type": name,
                "case": case,
                "values": to_plain(store, message, (Nodetype.NAME, name)),
                "cdr": bytes(cdr).hex(),
            })
    with open(args.out, "w", encoding="utf-8") as f:
        yaml.safe_dump(corpus, f, allow_unicode=True, sort_keys=False)
    print(f"wrote {len(corpus)} messages of {len(defs)} types", file=sys.stderr)


if __name__ == "__main__":
    main()
