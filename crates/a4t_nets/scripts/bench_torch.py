#!/usr/bin/env python3
"""PyTorch side of `cargo bench -p a4t_nets` (issue #4, section 8): the same backbones through
torchvision on the same libtorch 2.11, one 1x3x360x640 frame, eval mode, no grad, and
torchvision's C++ roi_align on the same 512-box workload. Prints the lines of bench_nets.rs.

Needs torch 2.11.0 + torchvision 0.26.0 with dependencies (see gen_fixtures.py):
    A4T_BENCH_ITERS=5 python crates/a4t_nets/scripts/bench_torch.py
"""

import os
import time

import torch
import torchvision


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


def features(model):
    def run(x):
        y = model.maxpool(model.relu(model.bn1(model.conv1(x))))
        for layer in (model.layer1, model.layer2, model.layer3, model.layer4):
            y = layer(y)
        return y
    return run


def main():
    iters = max(1, int(os.environ.get("A4T_BENCH_ITERS", "5")))
    print(f"device cpu threads {torch.get_num_threads()} iters {iters} (torch {torch.__version__})")
    torch.manual_seed(0)
    image = torch.rand(1, 3, 360, 640)
    with torch.no_grad():
        for name, ctor in (("resnet18 features", torchvision.models.resnet18),
                           ("resnet50 features", torchvision.models.resnet50)):
            run = features(ctor().eval())
            median, lo, cpu = time_ms(iters, lambda: run(image))
            print(f"{name:<36} 1x3x360x640  wall median {median:8.1f} ms  min {lo:8.1f} ms  cpu {cpu:8.1f} ms")
        feats = torch.rand(1, 256, 23, 40)
        xy = torch.rand(512, 2) * 500.0
        wh = torch.rand(512, 2) * 200.0 + 8.0
        boxes = torch.cat([torch.zeros(512, 1), xy, xy + wh], 1)
        op = lambda: torchvision.ops.roi_align(feats, boxes, (7, 7), 1.0 / 16.0, 2, True)
        median, lo, cpu = time_ms(iters, op)
        print(f"{'roi_align 7x7 on 256x23x40':<36} 512 boxes    wall median {median:8.1f} ms  min {lo:8.1f} ms  cpu {cpu:8.1f} ms")


if __name__ == "__main__":
    main()
