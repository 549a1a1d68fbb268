#!/usr/bin/env python3
"""Converts torchvision weights to safetensors for a4t_nets (tch can trip on raw .pth files).

    python convert_torchvision.py STATE_DICT.pth OUT.safetensors
        a torchvision ResNet state dict (e.g. resnet50-11ad3fa6.pth) -> safetensors, names
        unchanged; load it with `Checkpoint::read(..)?.load_into(&vs, LoadMode::AllowUnused)`
        (AllowUnused skips fc.* when the Rust network has no classifier).

    python convert_torchvision.py --random-resnet 50 OUT.safetensors
        a randomly initialised torchvision resnet50 (batch-norm statistics randomised too) and
        OUT.reference.safetensors with an input `image` [1, 3, 64, 96] and its eval-mode
        outputs `c2`..`c5` and `logits`, for the test
        `A4T_TORCHVISION_RESNET=OUT.safetensors cargo test --release -p a4t_nets -- --ignored`.

Needs torch 2.11.0 and torchvision 0.26.0 with their dependencies (see gen_fixtures.py).
"""

import argparse
import json
import struct

import torch
import torchvision

DTYPES = {torch.float32: "F32", torch.float64: "F64", torch.float16: "F16", torch.bfloat16: "BF16",
          torch.int64: "I64", torch.int32: "I32", torch.uint8: "U8", torch.bool: "BOOL"}


def write_safetensors(tensors, metadata, path):
    """The safetensors format by hand (8-byte little-endian header size, JSON, raw data)."""
    header, chunks, offset = {"__metadata__": metadata}, [], 0
    for name, t in tensors.items():
        t = t.detach().contiguous().cpu()
        data = t.numpy().tobytes() if t.dtype != torch.bfloat16 else t.view(torch.int16).numpy().tobytes()
        header[name] = {"dtype": DTYPES[t.dtype], "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        chunks.append(data)
        offset += len(data)
    h = json.dumps(header, separators=(",", ":")).encode()
    h += b" " * ((8 - len(h) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(h)))
        f.write(h)
        for c in chunks:
            f.write(c)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("input", nargs="?", help="state dict (.pth)")
    ap.add_argument("output")
    ap.add_argument("--random-resnet", type=int, choices=[18, 34, 50])
    args = ap.parse_args()
    if args.random_resnet:
        torch.manual_seed(0)
        model = getattr(torchvision.models, f"resnet{args.random_resnet}")()
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.weight.data.uniform_(0.5, 1.5)
                m.bias.data.normal_(0.0, 0.1)
                m.running_mean.normal_(0.0, 0.1)
                m.running_var.uniform_(0.5, 1.5)
        model.eval()
        image = torch.rand(1, 3, 64, 96)
        with torch.no_grad():
            y = model.maxpool(model.relu(model.bn1(model.conv1(image))))
            outs = {}
            for i, layer in enumerate((model.layer1, model.layer2, model.layer3, model.layer4)):
                y = layer(y)
                outs[f"c{i + 2}"] = y
            outs["logits"] = model.fc(torch.flatten(model.avgpool(y), 1))
        write_safetensors(model.state_dict(), {"source": f"torchvision {torchvision.__version__} resnet{args.random_resnet} random"}, args.output)
        ref = args.output.removesuffix(".safetensors") + ".reference.safetensors"
        write_safetensors({"image": image, **outs}, {"depth": str(args.random_resnet)}, ref)
    else:
        state = torch.load(args.input, map_location="cpu", weights_only=True)
        write_safetensors(state, {"source": args.input}, args.output)


if __name__ == "__main__":
    main()
