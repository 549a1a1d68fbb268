#!/usr/bin/env bash
# Speed of the a4t_nets networks against the same architectures in PyTorch (issue #4, §8):
# inference time per 640x360 frame on this machine, Rust (tch) and Python on the same
# libtorch 2.11, in one command.
#
#   scripts/bench-nets.sh [-r ROUNDS] [-n ITERS] [--only LIST] [--skip LIST] [--no-detector]
#                         [-t THREADS] [--boost]
#
#   -r ROUNDS      Rust/PyTorch rounds (default 2); the table shows the median of the rounds
#   -n ITERS       timed frames per network and round, after one warm-up (default 5)
#   --only LIST    comma-separated name substrings: only these networks (e.g. resnet50)
#   --skip LIST    comma-separated name substrings to leave out
#   -t THREADS     intra-op threads of both sides (OMP_NUM_THREADS; default: libtorch's, one
#                  per core); -t 1 gives CPU times free of OpenMP spin-waiting
#   --no-detector  leave out the AffordanceNet detectors (Rust only, slow at paper size)
#   --boost        run the timed part (not the build) at a higher scheduling priority (root:
#                  a new session whose autogroup gets nice -10, or renice without autogroups),
#                  so that a machine shared with builds and training gives steadier figures;
#                  the bench's two threads then take most of the cores for its duration
#   DET_ITERS=k    timed frames of each detector (default 2)
#
# 1. makes the bench venv `.venv-bench` with torch==2.11.0 and torchvision==0.26.0 (once;
#    idempotent; the full PyPI wheel, which `import torch` needs, ~4.6 GB) and checks that
#    its libtorch_cpu.so is the one the Rust build links (LIBTORCH, .cargo/config.toml);
# 2. builds the Rust bench (`cargo bench -p a4t_nets --no-run`);
# 3. runs crates/a4t_nets/benches/bench_nets.rs and crates/a4t_nets/scripts/bench_torch.py
#    alternately (Rust, PyTorch, then PyTorch, Rust, ...) with the same iteration count; in
#    the first round the Rust side writes its var-store layouts and the Python side checks
#    that its models have the same parameter names and shapes, and, for the two small
#    networks it builds by hand, that with the Rust weights it gives the Rust outputs
#    (exit status 1 if not);
# 4. prints one table: network, Rust ms, PyTorch ms, Rust/PyTorch (wall median per frame,
#    median over rounds), the same in CPU ms (all threads), and /proc/loadavg before/after.
# Raw outputs go to out/bench-nets/. Other processes on the machine skew wall times: read
# the load figures, and the CPU columns as a second opinion.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
repo_root="$(pwd)"
args=("$@")

rounds=2
iters="${A4T_BENCH_ITERS:-5}"
only=""
skip=""
detector=1
boost=0
while [ $# -gt 0 ]; do
  case "$1" in
    -r) rounds="$2"; shift 2 ;;
    -n) iters="$2"; shift 2 ;;
    -t) export OMP_NUM_THREADS="$2" MKL_NUM_THREADS="$2"; shift 2 ;;
    --only) only="$2"; shift 2 ;;
    --skip) skip="$2"; shift 2 ;;
    --no-detector) detector=0; shift ;;
    --boost) boost=1; shift ;;
    -h|--help) sed -n '2,35p' "$0"; exit 0 ;;
    *) echo "bench-nets.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done

# --boost: rerun in a session of its own, so that its autogroup (Linux gives each session one,
# and shares the CPUs between autogroups before nice values count) can be raised alone.
if [ "$boost" = 1 ] && [ -z "${A4T_BENCH_SESSION:-}" ]; then
  A4T_BENCH_SESSION=1 exec setsid -w "$0" "${args[@]}"
fi

TORCH_VERSION="2.11.0"
TORCHVISION_VERSION="0.26.0"
venv="$repo_root/.venv-bench"
py="$venv/bin/python"
out="$repo_root/out/bench-nets"
mkdir -p "$out"

# 1. The bench venv.
venv_ok() {
  [ -x "$py" ] && "$py" - "$TORCH_VERSION" "$TORCHVISION_VERSION" <<'PY' >/dev/null 2>&1
import sys
import torch, torchvision
sys.exit(not (torch.__version__.split("+")[0] == sys.argv[1]
              and torchvision.__version__.split("+")[0] == sys.argv[2]))
PY
}
if ! venv_ok; then
  echo "bench-nets.sh: installing torch==$TORCH_VERSION torchvision==$TORCHVISION_VERSION into $venv" >&2
  [ -x "$py" ] || "${PYTHON:-python3.11}" -m venv "$venv"
  "$py" -m pip install --quiet "torch==$TORCH_VERSION" "torchvision==$TORCHVISION_VERSION"
  venv_ok || { echo "bench-nets.sh: $venv cannot import torch $TORCH_VERSION" >&2; exit 1; }
fi
libtorch="${LIBTORCH:-$repo_root/.venv/lib/python3.11/site-packages/torch}"
py_libtorch="$("$py" -c 'import os, torch; print(os.path.dirname(torch.__file__))')"
if cmp -s "$libtorch/lib/libtorch_cpu.so" "$py_libtorch/lib/libtorch_cpu.so"; then
  same_lib="same libtorch_cpu.so on both sides ($libtorch)"
else
  same_lib="WARNING: the Rust build's libtorch_cpu.so ($libtorch) differs from PyTorch's ($py_libtorch)"
fi

# 2. The Rust bench.
echo "bench-nets.sh: building the Rust bench" >&2
bench_bin="$(cargo bench -p a4t_nets --no-run --message-format=json-render-diagnostics | "$py" -c '
import json, sys
for line in sys.stdin:
    try:
        msg = json.loads(line)
    except ValueError:
        continue
    if msg.get("reason") == "compiler-artifact" and msg["target"]["name"] == "bench_nets" \
            and msg.get("executable"):
        print(msg["executable"])
')"
if [ -z "$bench_bin" ]; then
  echo "bench-nets.sh: the Rust bench did not build" >&2
  exit 1
fi

# 3. Alternate runs.
priority="normal priority"
if [ "$boost" = 1 ]; then
  if [ "$(cat /proc/sys/kernel/sched_autogroup_enabled 2>/dev/null)" = 1 ] \
      && echo -10 2>/dev/null >/proc/self/autogroup; then
    priority="boosted: autogroup nice -10"
  elif renice -n -10 -p $$ >/dev/null 2>&1; then
    priority="boosted: nice -10"
  else
    echo "bench-nets.sh: --boost needs root; running at normal priority" >&2
  fi
fi
rm -f "$out"/rust.*.txt "$out"/torch.*.txt "$out"/detector.txt
rm -rf "$out/layout"
load_before="$(cut -d' ' -f1-3 /proc/loadavg)"
export A4T_BENCH_ITERS="$iters" A4T_BENCH_ONLY="$only" A4T_BENCH_SKIP="detect${skip:+,$skip}"
run_rust() {
  echo "bench-nets.sh: round $1 Rust (load $(cut -d' ' -f1 /proc/loadavg))" >&2
  if [ "$1" = 1 ]; then
    A4T_BENCH_LAYOUT="$out/layout" "$bench_bin" >"$out/rust.$1.txt"
  else
    "$bench_bin" >"$out/rust.$1.txt"
  fi
}
run_torch() {
  echo "bench-nets.sh: round $1 PyTorch (load $(cut -d' ' -f1 /proc/loadavg))" >&2
  if [ "$1" = 1 ]; then
    A4T_BENCH_LAYOUT="$out/layout" "$py" crates/a4t_nets/scripts/bench_torch.py >"$out/torch.$1.txt"
  else
    "$py" crates/a4t_nets/scripts/bench_torch.py >"$out/torch.$1.txt"
  fi
}
for ((r = 1; r <= rounds; r++)); do
  if [ $((r % 2)) = 1 ]; then
    run_rust "$r"; run_torch "$r"
  else
    run_torch "$r"; run_rust "$r"
  fi
done
if [ "$detector" = 1 ] && { [ -z "$only" ] || [[ "$only" == *detect* || "$only" == *affordance* ]]; }; then
  echo "bench-nets.sh: detectors, Rust only (load $(cut -d' ' -f1 /proc/loadavg))" >&2
  A4T_BENCH_ITERS="${DET_ITERS:-2}" A4T_BENCH_ONLY="detect" A4T_BENCH_SKIP="$skip" \
    "$bench_bin" >"$out/detector.txt"
fi
load_after="$(cut -d' ' -f1-3 /proc/loadavg)"

# 4. The table.
"$py" - "$out" "$rounds" "$iters" "$load_before" "$load_after" "$same_lib" "$priority" <<'PY'
import glob, os, re, statistics, sys

out, rounds, iters, load_before, load_after, same_lib, priority = sys.argv[1:]
line = re.compile(r"^(.{36}) (.+?)\s+wall median\s+([\d.]+) ms\s+min\s+([\d.]+) ms\s+cpu\s+([\d.]+) ms")

def parse(path):
    rows = {}
    with open(path) as f:
        for text in f:
            m = line.match(text)
            if m:
                rows[m.group(1).strip()] = (float(m.group(3)), float(m.group(4)), float(m.group(5)))
    return rows

def runs(prefix):
    return [parse(p) for p in sorted(glob.glob(os.path.join(out, f"{prefix}.*.txt")))]

rust, torch = runs("rust"), runs("torch")
names = list(rust[0]) if rust else []
names += [n for n in (torch[0] if torch else {}) if n not in names]

def med(side, name, i):
    values = [r[name][i] for r in side if name in r]
    return statistics.median(values) if values else None

def fmt(x, width=9, digits=1):
    return f"{x:{width}.{digits}f}" if x is not None else " " * (width - 1) + "-"

print(f"\nInference per 1x3x360x640 frame, {iters} frames per network and round after one warm-up, "
      f"median of {rounds} rounds (Rust and PyTorch alternately); {same_lib}")
def threads(prefix):
    path = os.path.join(out, f"{prefix}.1.txt")
    m = re.search(r"threads (\d+)", open(path).read()) if os.path.exists(path) else None
    return m.group(1) if m else "?"

print(f"threads: Rust {threads('rust')}, PyTorch {threads('torch')}")
print(f"load (1/5/15 min) before: {load_before}   after: {load_after}   cores: {os.cpu_count()}   {priority}\n")
head = f"{'network':<36} {'Rust ms':>9} {'PyTorch ms':>10} {'Rust/PyT':>8}   {'Rust CPU':>9} {'PyT CPU':>9} {'CPU ratio':>9}"
print(head)
print("-" * len(head))
for name in names:
    r, t = med(rust, name, 0), med(torch, name, 0)
    rc, tc = med(rust, name, 2), med(torch, name, 2)
    ratio = fmt(r / t, 8, 2) if r and t else " " * 7 + "-"
    cratio = fmt(rc / tc, 9, 2) if rc and tc else " " * 8 + "-"
    print(f"{name:<36} {fmt(r)} {fmt(t, 10)} {ratio}   {fmt(rc)} {fmt(tc)} {cratio}")
det = os.path.join(out, "detector.txt")
if os.path.exists(det):
    for name, (median, lo, cpu) in parse(det).items():
        print(f"{name:<36} {fmt(median)} {'(Rust only)':>10} {'':>8}   {fmt(cpu)}")
print("\nper-round wall medians (ms):")
for name in names:
    rr = " ".join(fmt(x[name][0], 7) for x in rust if name in x)
    tt = " ".join(fmt(x[name][0], 7) for x in torch if name in x)
    print(f"  {name:<36} Rust {rr}   PyTorch {tt}")
print(f"\nraw outputs: {out}")
PY
