"""Graphs that carry a good model's metadata but do not fit it, made with
the onnx package (an independent writer), for the policy node's load check.

  python bad_models.py GOOD.onnx OUTDIR

writes into OUTDIR:
  wrong_input.onnx   obs [N, 48] -> actions [N, 12]
  wrong_output.onnx  obs [N, size] -> actions [N, 8]
  nan_output.onnx    actions NaN for every observation (a NaN bias)
  nan_on_input.onnx  actions sqrt(-|sum(obs)|): finite (-0) on a zero
                     observation, NaN on any real one
"""

import os
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper


def graph_model(good, inputs, outputs, nodes, initializers):
    graph = helper.make_graph(
        nodes,
        "bad",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", inputs])],
        [helper.make_tensor_value_info("actions", TensorProto.FLOAT, ["batch", outputs])],
        initializer=[numpy_helper.from_array(v, name=k) for k, v in initializers.items()],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    for prop in good.metadata_props:
        entry = model.metadata_props.add()
        entry.key, entry.value = prop.key, prop.value
    onnx.checker.check_model(model, full_check=True)
    return model


def main():
    good = onnx.load(sys.argv[1])
    out = sys.argv[2]
    os.makedirs(out, exist_ok=True)
    size = good.graph.input[0].type.tensor_type.shape.dim[1].dim_value
    linear = lambda i, o, w: (helper.make_node("MatMul", ["obs", "w"], ["actions"]), {"w": np.full((i, o), w, dtype=np.float32)})
    node, init = linear(48, 12, 0.01)
    onnx.save(graph_model(good, 48, 12, [node], init), os.path.join(out, "wrong_input.onnx"))
    node, init = linear(size, 8, 0.01)
    onnx.save(graph_model(good, size, 8, [node], init), os.path.join(out, "wrong_output.onnx"))
    nan = graph_model(
        good, size, 12,
        [helper.make_node("MatMul", ["obs", "w"], ["y"]), helper.make_node("Add", ["y", "b"], ["actions"])],
        {"w": np.zeros((size, 12), dtype=np.float32), "b": np.full((12,), np.nan, dtype=np.float32)},
    )
    onnx.save(nan, os.path.join(out, "nan_output.onnx"))
    on_input = graph_model(
        good, size, 12,
        [
            helper.make_node("MatMul", ["obs", "w"], ["s"]),
            helper.make_node("Abs", ["s"], ["a"]),
            helper.make_node("Neg", ["a"], ["n"]),
            helper.make_node("Sqrt", ["n"], ["actions"]),
        ],
        {"w": np.ones((size, 12), dtype=np.float32)},
    )
    onnx.save(on_input, os.path.join(out, "nan_on_input.onnx"))
    print(out)


if __name__ == "__main__":
    main()
