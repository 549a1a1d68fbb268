#!/usr/bin/env python3
"""PyTorch side of `cargo bench -p a4t_nets` (issue #4, section 8): the same architectures as
`benches/bench_nets.rs` on the same libtorch 2.11, one 1x3x360x640 frame, eval mode, no grad,
and torchvision's C++ roi_align on the same 512-box workload. Prints the lines of
bench_nets.rs; `scripts/bench-nets.sh` runs both alternately and prints the comparison.

- resnet18 / resnet50 features: torchvision.models.resnet18/50 (C2..C5, no pooling or fc).
- resnet18_w16 features and the DeepLabv3+ normals models: built here layer by layer as
  `src/backbone/resnet.rs` and `src/seg/deeplab.rs` build them (torchvision's ResNet cannot
  narrow its stem, and refuses dilated BasicBlocks), with the same module names, so that the
  state dicts match the Rust var stores entry for entry (`A4T_BENCH_LAYOUT`, below).
- Initialisation as the Rust side: Kaiming-normal fan-out convolutions, zero biases, batch
  norms at weight 1, bias 0, running mean 0, variance 1.

Environment, as bench_nets.rs: A4T_BENCH_ITERS (default 5), A4T_BENCH_ONLY and A4T_BENCH_SKIP
(comma-separated name substrings), A4T_BENCH_LAYOUT (a folder where bench_nets.rs wrote
`<slug>.txt` layouts: each model's state dict must match its file, else exit status 1).

Needs torch 2.11.0 + torchvision 0.26.0 with dependencies (scripts/bench-nets.sh makes the
venv `.venv-bench`):
    A4T_BENCH_ITERS=5 .venv-bench/bin/python crates/a4t_nets/scripts/bench_torch.py
"""

import json
import os
import struct
import sys
import time

import torch
import torch.nn.functional as F
import torchvision
from torch import nn
from torchvision.models.resnet import Bottleneck, conv1x1


def time_ms(iters, f):
    f()
    cpu0 = time.process_time()
    times = []
    for _ in range(iters):
        t = time.perf_counter()
        f()
        times.append((time.perf_counter() - t) * 1e3)
    cpu = (time.process_time() - cpu0) * 1e3 / iters
    times.sort()
    return times[len(times) // 2], times[0], cpu


def report(name, what, timing):
    median, lo, cpu = timing
    print(f"{name:<36} {what:<12} wall median {median:8.1f} ms  min {lo:8.1f} ms  cpu {cpu:8.1f} ms",
          flush=True)


def init_like_rust(model):
    """`layers::conv2d` and `layers::BatchNorm2d` initialisation (torchvision ResNet's)."""
    for m in model.modules():
        if isinstance(m, nn.Conv2d):
            nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            if m.bias is not None:
                nn.init.zeros_(m.bias)
        elif isinstance(m, nn.BatchNorm2d):
            nn.init.ones_(m.weight)
            nn.init.zeros_(m.bias)
    return model


class BasicBlock(nn.Module):
    """torchvision's BasicBlock with dilation on both 3x3 convolutions, as resnet.rs."""

    expansion = 1

    def __init__(self, inplanes, planes, stride=1, downsample=None, dilation=1):
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 3, stride, dilation, dilation, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(planes, planes, 3, 1, dilation, dilation, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.downsample = downsample

    def forward(self, x):
        identity = x
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        if self.downsample is not None:
            identity = self.downsample(x)
        out += identity
        return self.relu(out)


class ResNet(nn.Module):
    """`ResNet::new` of resnet.rs: base `width` for the stem and layer1 (torchvision: 64),
    torchvision's `_make_layer` with its running inplanes and dilation; no classifier."""

    def __init__(self, block, layers, width=64, replace_stride_with_dilation=(False,) * 3):
        super().__init__()
        self.conv1 = nn.Conv2d(3, width, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        inplanes, dilation = width, 1
        for i, blocks in enumerate(layers):
            planes = width << i
            stride = 1 if i == 0 else 2
            previous_dilation = dilation
            if i > 0 and replace_stride_with_dilation[i - 1]:
                dilation *= stride
                stride = 1
            out = planes * block.expansion
            downsample = None
            if stride != 1 or inplanes != out:
                downsample = nn.Sequential(conv1x1(inplanes, out, stride), nn.BatchNorm2d(out))
            if block is Bottleneck:
                mods = [Bottleneck(inplanes, planes, stride, downsample, dilation=previous_dilation)]
                mods += [Bottleneck(out, planes, dilation=dilation) for _ in range(1, blocks)]
            else:
                mods = [block(inplanes, planes, stride, downsample, previous_dilation)]
                mods += [block(out, planes, dilation=dilation) for _ in range(1, blocks)]
            setattr(self, f"layer{i + 1}", nn.Sequential(*mods))
            inplanes = out
        self.out_channels = [width * block.expansion << i for i in range(4)]

    def forward(self, x):
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        c2 = self.layer1(x)
        c3 = self.layer2(c2)
        c4 = self.layer3(c3)
        c5 = self.layer4(c4)
        return c2, c3, c4, c5


def torchvision_features(model):
    """C2..C5 of a torchvision ResNet (its avgpool and fc are not run), all four kept, as
    `ResNet::forward_features` returns them."""
    def run(x):
        y = model.maxpool(model.relu(model.bn1(model.conv1(x))))
        c2 = model.layer1(y)
        c3 = model.layer2(c2)
        c4 = model.layer3(c3)
        return c2, c3, c4, model.layer4(c4)
    return run


class ConvBnRelu(nn.Module):
    """`layers::ConvBnRelu` (no in-place ReLU, as the Rust `.relu()`)."""

    def __init__(self, cin, cout, kernel, dilation=1):
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, kernel, 1, dilation * (kernel - 1) // 2, dilation, bias=False)
        self.bn = nn.BatchNorm2d(cout)

    def forward(self, x):
        return F.relu(self.bn(self.conv(x)))


class Aspp(nn.Module):
    def __init__(self, cin, channels, rates, dropout):
        super().__init__()
        self.branches = nn.ModuleList(
            [ConvBnRelu(cin, channels, 1)] + [ConvBnRelu(cin, channels, 3, r) for r in rates])
        self.pool = ConvBnRelu(cin, channels, 1)
        self.project = ConvBnRelu((len(rates) + 2) * channels, channels, 1)
        self.dropout = dropout

    def forward(self, x):
        n, _, h, w = x.shape
        outs = [b(x) for b in self.branches]
        outs.append(self.pool(F.adaptive_avg_pool2d(x, 1)).expand(n, -1, h, w))
        return F.dropout(self.project(torch.cat(outs, 1)), self.dropout, self.training)


class Decoder(nn.Module):
    def __init__(self, c2, aspp_channels, low, channels):
        super().__init__()
        self.reduce = ConvBnRelu(c2, low, 1)
        self.fuse = nn.ModuleList(
            [ConvBnRelu(aspp_channels + low, channels, 3), ConvBnRelu(channels, channels, 3)])


class NormalsNet(nn.Module):
    """`seg::NormalsNet`: DeepLabv3+ (deeplab.rs) with 3 outputs, L2-normalised per pixel."""

    def __init__(self, block, layers, width, output_stride, rates, aspp_channels, dropout,
                 low_level_channels, decoder_channels, out_channels=3):
        super().__init__()
        rsd = {8: (False, True, True), 16: (False, False, True), 32: (False, False, False)}
        self.backbone = ResNet(block, layers, width, rsd[output_stride])
        c2, _, _, c5 = self.backbone.out_channels
        self.aspp = Aspp(c5, aspp_channels, rates, dropout)
        self.decoder = Decoder(c2, aspp_channels, low_level_channels, decoder_channels)
        self.classifier = nn.Conv2d(decoder_channels, out_channels, 1, bias=True)

    def forward(self, image):
        logits = self.logits(image)
        norm = logits.square().sum(1, keepdim=True).clamp_min(1e-24).sqrt()
        return logits / norm

    def logits(self, image):
        """`DeepLabV3Plus::forward_t`: the raw outputs before the L2 normalisation."""
        h, w = image.shape[-2:]
        c2, _, _, c5 = self.backbone(image)
        encoded = self.aspp(c5)
        low = self.decoder.reduce(c2)
        up = F.interpolate(encoded, size=low.shape[-2:], mode="bilinear", align_corners=False)
        ys = torch.cat([up, low], 1)
        for conv in self.decoder.fuse:
            ys = conv(ys)
        return F.interpolate(self.classifier(ys), size=(h, w), mode="bilinear", align_corners=False)


def deeplab_small():
    """DeepLabConfig::small(): ResNet-18 at width 16, output stride 16, 64-channel heads."""
    return NormalsNet(BasicBlock, [2, 2, 2, 2], 16, 16, [6, 12, 18], 64, 0.5, 16, 64)


def deeplab_paper():
    """DeepLabConfig::paper(): ResNet-50, output stride 16, ASPP 6/12/18, 256/48/256."""
    return NormalsNet(Bottleneck, [3, 4, 6, 3], 64, 16, [6, 12, 18], 256, 0.5, 48, 256)


def check_layout(layout_dir, slug, model):
    """The state dict of `model` against the Rust var store layout `<slug>.txt`."""
    if not layout_dir:
        return True
    path = os.path.join(layout_dir, f"{slug}.txt")
    if not os.path.exists(path):
        print(f"layout {slug}: no {path}", file=sys.stderr)
        return False
    rust = {}
    with open(path) as f:
        for line in f:
            name, _, dims = line.strip().partition(" ")
            rust[name] = [int(d) for d in dims.split(",") if d]
    ours = {k: list(v.shape) for k, v in model.state_dict().items()}
    missing = sorted(set(ours) - set(rust))
    extra = sorted(set(rust) - set(ours))
    shapes = sorted(k for k in set(ours) & set(rust) if ours[k] != rust[k])
    if missing or extra or shapes:
        print(f"layout {slug}: MISMATCH only in PyTorch {missing[:5]} only in Rust {extra[:5]} "
              f"shapes {[(k, ours[k], rust[k]) for k in shapes[:5]]}", file=sys.stderr)
        return False
    params = sum(v.numel() for k, v in model.state_dict().items() if "num_batches" not in k)
    print(f"layout {slug}: {len(ours)} entries, {params} values, same names and shapes as Rust",
          file=sys.stderr)
    return True


def read_safetensors(path):
    """name -> tensor of a safetensors file (F32 and I64 only; no `safetensors` package)."""
    with open(path, "rb") as f:
        (size,) = struct.unpack("<Q", f.read(8))
        header = json.loads(f.read(size))
        data = f.read()
    dtypes = {"F32": torch.float32, "I64": torch.int64}
    tensors = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        start, end = info["data_offsets"]
        t = torch.frombuffer(bytearray(data[start:end]), dtype=dtypes[info["dtype"]])
        tensors[name] = t.reshape(info["shape"])
    return tensors


def check_outputs(layout_dir, slug, model, run):
    """With the Rust weights of `<slug>.safetensors` loaded, `run` reproduces the Rust outputs
    on the Rust frame up to rounding (1e-4 of the largest value; usually they agree bit for
    bit), and the weights are put back afterwards. True when there is no file."""
    path = os.path.join(layout_dir or "", f"{slug}.safetensors")
    if not layout_dir or not os.path.exists(path):
        return True
    tensors = read_safetensors(path)
    image = tensors.pop("__image__")
    want = {k[len("__output__."):]: tensors.pop(k) for k in list(tensors) if k.startswith("__output__.")}
    saved = {k: v.clone() for k, v in model.state_dict().items()}
    model.load_state_dict(tensors, strict=True)
    got = run(image)
    got = dict(zip(("c2", "c3", "c4", "c5"), got)) if isinstance(got, tuple) else {"logits": got}
    model.load_state_dict(saved, strict=True)
    ok = True
    for name, w in want.items():
        err = (got[name] - w).abs().max().item()
        scale = w.abs().max().item()
        good = err <= 1e-4 * scale
        ok &= good
        print(f"outputs {slug}.{name}: max |PyTorch - Rust| {err:.2e} (max |value| {scale:.2e})"
              f"{'' if good else ' MISMATCH'}", file=sys.stderr)
    return ok


def main():
    iters = max(1, int(os.environ.get("A4T_BENCH_ITERS", "5")))
    only = [s.strip() for s in os.environ.get("A4T_BENCH_ONLY", "").split(",") if s.strip()]
    skip = [s.strip() for s in os.environ.get("A4T_BENCH_SKIP", "").split(",") if s.strip()]
    layout_dir = os.environ.get("A4T_BENCH_LAYOUT")

    def wants(name):
        return (not only or any(s in name for s in only)) and not any(s in name for s in skip)

    print(f"device cpu threads {torch.get_num_threads()} iters {iters} (torch {torch.__version__})",
          flush=True)
    torch.manual_seed(0)
    image = torch.rand(1, 3, 360, 640)
    frame = "1x3x360x640"
    ok = True
    with torch.no_grad():
        for name, slug, make in (
                ("resnet18 features", "resnet18", lambda: torchvision.models.resnet18()),
                ("resnet18_w16 features", "resnet18_w16", lambda: ResNet(BasicBlock, [2, 2, 2, 2], 16)),
                ("resnet50 features", "resnet50", lambda: torchvision.models.resnet50()),
                ("deeplabv3+ normals small (r18_w16)", "deeplabv3p_normals_small", deeplab_small),
                ("deeplabv3+ normals paper (r50 os16)", "deeplabv3p_normals_paper", deeplab_paper)):
            if not wants(name):
                continue
            model = init_like_rust(make()).eval()
            if isinstance(model, torchvision.models.ResNet):
                # Rust builds the backbone without classifier: compare the rest.
                layout_model = nn.Module()
                for k, v in model.named_children():
                    if k != "fc":
                        layout_model.add_module(k, v)
                run = torchvision_features(model)
            else:
                layout_model = model
                run = model
            ok &= check_layout(layout_dir, slug, layout_model)
            ok &= check_outputs(layout_dir, slug, model, getattr(model, "logits", run))
            report(name, frame, time_ms(iters, lambda: run(image)))
        name = "roi_align 7x7 on 256x23x40"
        if wants(name):
            feats = torch.rand(1, 256, 23, 40)
            xy = torch.rand(512, 2) * 500.0
            wh = torch.rand(512, 2) * 200.0 + 8.0
            boxes = torch.cat([torch.zeros(512, 1), xy, xy + wh], 1)
            op = lambda: torchvision.ops.roi_align(feats, boxes, (7, 7), 1.0 / 16.0, 2, True)
            report(name, "512 boxes", time_ms(iters, op))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
