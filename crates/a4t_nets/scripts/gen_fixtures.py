#!/usr/bin/env python3
"""Generates the torchvision reference fixtures of a4t_nets' tests.

Needs torch 2.11.0 and torchvision 0.26.0 with their dependencies (the lean .venv of
scripts/setup-libtorch.sh cannot `import torch`), for example:

    python3.11 -m venv /tmp/tv && /tmp/tv/bin/pip install torch==2.11.0 torchvision==0.26.0
    /tmp/tv/bin/python crates/a4t_nets/scripts/gen_fixtures.py

Writes into crates/a4t_nets/fixtures/:
- resnet{18,50}_state_dict_layout.txt: one `name dtype shape` line per state-dict entry of
  torchvision.models.resnet{18,50}() (shape comma separated, empty for a scalar), in
  state-dict order;
- resnet50_features_1x3x64x96.txt: the shapes of layer1..layer4 outputs for a 1x3x64x96
  input, plain and with replace_stride_with_dilation=[False, True, True] (DeepLab's
  output stride 8) and [False, False, True] (output stride 16);
- f32_blocks_torchvision.safetensors: small torchvision BasicBlock/Bottleneck modules with
  random weights and batch-norm statistics, one input and their eval-mode outputs, to check
  the Rust blocks numerically (stride, dilation and downsample semantics included).
"""

import json
import os
import struct

import torch
import torchvision
from torchvision.models.resnet import BasicBlock, Bottleneck, conv1x1

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "fixtures")


def write_layout(model, path):
    with open(path, "w") as f:
        for name, t in model.state_dict().items():
            dtype = str(t.dtype).replace("torch.", "")
            f.write(f"{name} {dtype} {','.join(str(d) for d in t.shape)}\n")


def write_safetensors(tensors, metadata, path):
    """The safetensors format by hand (8-byte little-endian header size, JSON, raw data)."""
    header, chunks, offset = {"__metadata__": metadata}, [], 0
    for name, t in tensors.items():
        data = t.detach().contiguous().to(torch.float32).numpy().tobytes()
        header[name] = {"dtype": "F32", "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        chunks.append(data)
        offset += len(data)
    h = json.dumps(header, separators=(",", ":")).encode()
    h += b" " * ((8 - len(h) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(h)))
        f.write(h)
        for c in chunks:
            f.write(c)


def randomise_bn(module, gen):
    for m in module.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.weight.data = torch.rand(m.num_features, generator=gen) + 0.5
            m.bias.data = torch.randn(m.num_features, generator=gen) * 0.1
            m.running_mean = torch.randn(m.num_features, generator=gen) * 0.1
            m.running_var = torch.rand(m.num_features, generator=gen) + 0.5


def main():
    torch.manual_seed(0)
    write_layout(torchvision.models.resnet50(), os.path.join(OUT, "resnet50_state_dict_layout.txt"))
    write_layout(torchvision.models.resnet18(), os.path.join(OUT, "resnet18_state_dict_layout.txt"))

    with open(os.path.join(OUT, "resnet50_features_1x3x64x96.txt"), "w") as f:
        x = torch.zeros(1, 3, 64, 96)
        for dil in ([False, False, False], [False, False, True], [False, True, True]):
            m = torchvision.models.resnet50(replace_stride_with_dilation=dil).eval()
            with torch.no_grad():
                y = m.maxpool(m.relu(m.bn1(m.conv1(x))))
                shapes = []
                for layer in (m.layer1, m.layer2, m.layer3, m.layer4):
                    y = layer(y)
                    shapes.append(",".join(str(d) for d in y.shape))
            f.write(" ".join(["dilation=" + ",".join(str(int(d)) for d in dil)] + shapes) + "\n")

    gen = torch.Generator().manual_seed(1)
    cases = {
        # name: (block type, inplanes, planes, stride, dilation, with downsample)
        "basic_s1": (BasicBlock, 8, 8, 1, 1, False),
        "basic_s2_down": (BasicBlock, 8, 16, 2, 1, True),
        "bottleneck_s2_down": (Bottleneck, 8, 4, 2, 1, True),
        "bottleneck_d2": (Bottleneck, 16, 4, 1, 2, False),
    }
    tensors, meta = {}, {}
    x = torch.randn(2, 16, 9, 11, generator=gen)
    for name, (cls, inplanes, planes, stride, dilation, down) in cases.items():
        downsample = None
        if down:
            downsample = torch.nn.Sequential(
                conv1x1(inplanes, planes * cls.expansion, stride), torch.nn.BatchNorm2d(planes * cls.expansion)
            )
        if cls is BasicBlock:
            block = cls(inplanes, planes, stride, downsample)  # torchvision: BasicBlock has no dilation
        else:
            block = cls(inplanes, planes, stride, downsample, dilation=dilation)
        for p in block.parameters():
            if p.dim() == 4:
                p.data = torch.randn(p.shape, generator=gen) * (2.0 / p[0].numel()) ** 0.5
        randomise_bn(block, gen)
        block.eval()
        xin = x[:, :inplanes]
        with torch.no_grad():
            y = block(xin)
        for k, v in block.state_dict().items():
            if not k.endswith("num_batches_tracked"):
                tensors[f"{name}.{k}"] = v
        tensors[f"{name}.input"] = xin
        tensors[f"{name}.output"] = y
        meta[name] = json.dumps({"inplanes": inplanes, "planes": planes, "stride": stride, "dilation": dilation,
                                 "bottleneck": cls is Bottleneck, "downsample": down})
    meta["torch"] = torch.__version__
    meta["torchvision"] = torchvision.__version__
    write_safetensors(tensors, meta, os.path.join(OUT, "f32_blocks_torchvision.safetensors"))


if __name__ == "__main__":
    main()
