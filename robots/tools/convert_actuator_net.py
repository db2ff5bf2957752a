"""Converts legged_gym's ANYdrive actuator network (TorchScript) to ONNX.

    python robots/tools/convert_actuator_net.py robots/anymal_c/actuator_net/anydrive_v3_lstm.pt robots/anymal_c/actuator_net/anydrive_v3_lstm.onnx

The file (leggedrobotics/legged_gym, resources/actuator_nets/, BSD-3) is a
TorchScript `LSTMsea`: per joint, x = [position error, velocity] (the
target minus the joint position, and the joint velocity, as legged_gym's
`Anymal._compute_torques` feeds it) scaled by `in_scale` (2.0, 0.25), a
two-layer LSTM of 8 hidden units (batch first, one step), a linear layer to
one value, times `out_scale` (20): the joint's torque [N·m]. Its hidden and
cell states, [2, joints, 8], carry from one physics step to the next.

The TorchScript-based exporter cannot take a ScriptModule's tuple input,
so the same network is rebuilt from the file's weights as a plain module,
checked equal to the file on random inputs (every output, over 200 steps
with the state carried), and that module is exported: inputs `x`
[joints, 1, 2], `h0` and `c0` [2, joints, 8]; outputs `torque` [joints],
`hn`, `cn`; `joints` dynamic.
"""

import sys

import torch


class LstmSea(torch.nn.Module):
    def __init__(self, scripted):
        super().__init__()
        self.lstm = torch.nn.LSTM(input_size=2, hidden_size=8, num_layers=2, batch_first=True)
        self.linear = torch.nn.Linear(8, 1)
        self.register_buffer("in_scale", scripted.in_scale.detach().clone())
        self.register_buffer("out_scale", scripted.out_scale.detach().clone())
        own = {k: v for k, v in scripted.state_dict().items() if k.startswith(("lstm.", "linear."))}
        missing, unexpected = self.load_state_dict(own, strict=False)
        assert not unexpected and set(missing) <= {"in_scale", "out_scale"}, (missing, unexpected)

    def forward(self, x, h0, c0):
        y, (hn, cn) = self.lstm(x * self.in_scale, (h0, c0))
        # The file squeezes [joints, 1, 1] to [joints]; reshape keeps one joint a vector too.
        torque = self.out_scale * self.linear(y).reshape(-1)
        return torque, hn, cn


def main(source, target):
    scripted = torch.jit.load(source)
    plain = LstmSea(scripted).eval()
    generator = torch.Generator().manual_seed(0)
    joints = 12
    h = c = torch.zeros(2, joints, 8)
    hp = cp = torch.zeros(2, joints, 8)
    worst = 0.0
    with torch.inference_mode():
        for _ in range(200):
            x = torch.randn(joints, 1, 2, generator=generator) * torch.tensor([0.3, 5.0])
            expected, (h, c) = scripted(x, (h, c))
            got, hp, cp = plain(x, hp, cp)
            worst = max(worst, (expected - got).abs().max().item(), (h - hp).abs().max().item(), (c - cp).abs().max().item())
    assert worst < 1e-6, f"the rebuilt network differs from the file by {worst}"
    example = (torch.zeros(joints, 1, 2), torch.zeros(2, joints, 8), torch.zeros(2, joints, 8))
    torch.onnx.export(
        plain,
        example,
        target,
        input_names=["x", "h0", "c0"],
        output_names=["torque", "hn", "cn"],
        dynamic_axes={"x": {0: "joints"}, "h0": {1: "joints"}, "c0": {1: "joints"}, "torque": {0: "joints"}, "hn": {1: "joints"}, "cn": {1: "joints"}},
        opset_version=17,
        dynamo=False,
    )
    print(f"wrote {target}: the rebuilt network equals {source} within {worst:.1e} over 200 steps of 12 joints")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
