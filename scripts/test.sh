#!/usr/bin/env bash
# The project's test command (README "Run the tests"; .ci/run calls exactly this).
# 1. installs libtorch for the networks crate into ./.venv (once; idempotent),
# 2. runs every test of the workspace in release mode: the solver, the ray tracer and the
#    networks are too slow unoptimised, and one profile means one build for tests and runs.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -f scripts/setup-libtorch.sh ]; then
  bash scripts/setup-libtorch.sh
fi
cargo test --workspace --release "$@"
