#!/usr/bin/env bash
# The README's main job, for a fresh clone: installs libtorch 2.11 CPU into ./.venv (once;
# scripts/setup-libtorch.sh), builds the CLI in release mode, then runs `a4t demo`, the
# whole pipeline with the shipped networks on a few generated scenes. Arguments go to
# `a4t demo` (e.g. --out DIR --scenes N --seed S).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup-libtorch.sh >&2
cargo run --release -p a4t_cli -- demo "$@"
