"""Generates and evaluates an a4t dataset as Ray tasks (README "Scaling out").

Each task runs one `--shard K/N` of the same run; the driver then merges. Shards are
deterministic per scene index, so Ray's retries of a failed task rewrite identical bytes.

    python scripts/cluster/ray_synth_eval.py --data /shared/a4t/ds --scenes 100000 --shards 64

`--data` must be on storage every node sees. Needs `pip install ray` and the `a4t` binary
on every node (`--a4t PATH`). Ray connects to a running cluster if there is one
(`ray start --head` / `RAY_ADDRESS`), else starts a local one.
"""
import argparse
import os
import shutil
import subprocess

import ray


def run(cmd, cpus):
    env = dict(os.environ, RAYON_NUM_THREADS=str(cpus), OMP_NUM_THREADS=str(cpus))
    subprocess.run(cmd, check=True, env=env)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True)
    p.add_argument("--scenes", type=int, default=10000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--shards", type=int, default=16)
    p.add_argument("--cpus", type=int, default=4, help="cores per task")
    p.add_argument("--split", default="test")
    p.add_argument("--a4t", default=shutil.which("a4t") or "a4t")
    a = p.parse_args()

    @ray.remote(num_cpus=a.cpus, max_retries=3)
    def task(cmd):
        run(cmd, a.cpus)

    ray.init()
    n = a.shards
    synth = [a.a4t, "synth", "--out", a.data, "--scenes", str(a.scenes), "--seed", str(a.seed)]
    ray.get([task.remote(synth + ["--shard", f"{k}/{n}"]) for k in range(n)])
    run([a.a4t, "synth", "--out", a.data, "--merge-shards"], a.cpus)
    out = os.path.join(a.data, "eval")
    evaluate = [a.a4t, "eval", "depth", "--data", a.data, "--split", a.split, "--out", out]
    ray.get([task.remote(evaluate + ["--shard", f"{k}/{n}"]) for k in range(n)])
    run([a.a4t, "eval", "merge", "--out", out], a.cpus)
    print(f"tables in {out}/table_ii.md")


if __name__ == "__main__":
    main()
