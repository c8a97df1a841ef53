#!/usr/bin/env bash
# The whole test suite, as a new user (and CI) runs it: `bash tests/run-all.sh`.
# Installs what it needs: a Python virtualenv (.venv) with the pinned packages of
# tests/python/requirements.txt. Rust tests and the FMU are built in one profile (dev).
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== Build (dev profile, rerun feature: tests/rerun_memory.rs and the FMU's rerun parameter need it)"
# `cargo build --all-targets` compiles with the same features as `cargo test --all-targets`
# (dev-dependencies included), so the test step below reuses it, and it puts the slosh binary
# and libslosh.so in target/debug (cargo test alone leaves the cdylib in target/debug/deps).
cargo build --all-targets --features rerun

echo "== Rust tests"
cargo test --all-targets --features rerun

echo "== Rerun: a short .rrd run for tests/python/test_rerun.py (the dev-profile binary just built)"
rm -rf target/rerun-test
"${CARGO_TARGET_DIR:-target}/debug/slosh" run cases/dambreak_2d.toml --l0 0.02 --until 0.1 --quiet \
  --out target/rerun-test --rrd target/rerun-test/run.rrd

echo "== Python environment (.venv, pinned)"
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install -q --disable-pip-version-check -r tests/python/requirements.txt

# --- artefacts the Python tests need (FMU, rerun files) are built here ---
# The binary and libslosh.so of the build above: `cargo run` would rebuild much of the rerun
# stack (without dev-dependencies, shared crates get other features).
echo "== FMU (target/fmu/slosh.fmu from the build above: dev profile, rerun feature)"
"${CARGO_TARGET_DIR:-target}/debug/slosh" fmu build

echo "== Python tests"
set +e
.venv/bin/python -m pytest tests/python -q
rc=$?
set -e
# pytest exits 5 when it collects no test: that is not a failure of the suite.
if [ "$rc" -ne 0 ] && [ "$rc" -ne 5 ]; then
  exit "$rc"
fi
echo "== all tests passed"
