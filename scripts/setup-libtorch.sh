#!/usr/bin/env bash
# Installs libtorch 2.11 (from the PyPI torch==2.11.0 wheel, the version tch 0.24 expects)
# into a virtual environment at the repository root, `.venv`, and prints the LIBTORCH path.
#
#   scripts/setup-libtorch.sh          lean CPU-only install (~1.3 GB): enough for building
#                                      and running a4t_nets on CPU through LIBTORCH=
#   scripts/setup-libtorch.sh --full   full install with its CUDA dependencies (~4.6 GB),
#                                      for GPU machines
#
# Idempotent: skips the install when .venv already holds torch 2.11.0 (a --full request
# over a lean install adds the missing dependencies). `.cargo/config.toml` points LIBTORCH
# at .venv/lib/python3.11/site-packages/torch, so `cargo build` needs no environment after it.
# Recipe: see "libtorch through tch" in DESIGN.md.
set -euo pipefail

TORCH_VERSION="2.11.0"
mode="lean"
for arg in "$@"; do
  case "$arg" in
    --full) mode="full" ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    *) echo "setup-libtorch.sh: unknown argument '$arg' (expected --full)" >&2; exit 2 ;;
  esac
done

repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$repo_root/.venv"
# .cargo/config.toml names python3.11 in the site-packages path: the venv must be 3.11.
python_bin="${PYTHON:-python3.11}"
if ! command -v "$python_bin" >/dev/null 2>&1; then
  echo "setup-libtorch.sh: $python_bin not found (the venv must use Python 3.11; set PYTHON=...)" >&2
  exit 1
fi

if [ ! -x "$venv/bin/python" ]; then
  "$python_bin" -m venv "$venv"
fi
py="$venv/bin/python"
libtorch="$venv/lib/python3.11/site-packages/torch"
marker="$venv/.a4t-libtorch-$mode"

installed_version() {
  "$py" - <<'PY' 2>/dev/null || true
from importlib.metadata import version
print(version("torch"))
PY
}

current="$(installed_version)"
if [ "${current%%+*}" = "$TORCH_VERSION" ] && [ -f "$libtorch/lib/libtorch_cpu.so" ] \
   && { [ -f "$marker" ] || [ -f "$venv/.a4t-libtorch-full" ]; }; then
  echo "setup-libtorch.sh: torch $current ($mode) already installed in $venv" >&2
else
  if [ "$mode" = "full" ]; then
    "$py" -m pip install --quiet "torch==$TORCH_VERSION"
  else
    # --no-deps: libtorch_cpu only needs the CUDA runtime and CUPTI stubs to load; cuDNN,
    # cuBLAS, NCCL... (3.3 GB) are only needed for GPU work.
    "$py" -m pip install --quiet --no-deps "torch==$TORCH_VERSION" \
      "nvidia-cuda-runtime==13.0.96.*" "nvidia-cuda-cupti==13.0.85.*"
  fi
  touch "$marker"
fi

echo "LIBTORCH=$libtorch"
