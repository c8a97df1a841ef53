#!/usr/bin/env bash
# The whole test suite, as a new user (and CI) runs it: `bash tests/run-all.sh`.
# Installs what it needs: a Python virtualenv (.venv) with the pinned packages of
# tests/python/requirements.txt. Rust tests and the FMU are built in one profile (dev), with
# the Rerun recorder compiled in (the CLI's and the FMU's `rerun` feature).
set -euo pipefail
cd "$(dirname "$0")/.."

FEATURES="slosh-cli/rerun"
TARGET="${CARGO_TARGET_DIR:-target}/debug"

echo "== Build (dev profile, every crate of the workspace, features $FEATURES)"
# `cargo build --all-targets` compiles with the same features as `cargo test --all-targets`
# (dev-dependencies included), so the test step below reuses it; it also leaves the slosh
# binary and libslosh_ffi.so in target/debug for the FMU and the Python hosts.
cargo build --workspace --all-targets --features "$FEATURES"

echo "== Rust tests"
cargo test --workspace --all-targets --features "$FEATURES"

echo "== Rerun: a short .rrd run for tests/python/test_rerun.py (the binary just built)"
rm -rf target/rerun-test
"$TARGET/slosh" run cases/dambreak_2d.toml --l0 0.02 --until 0.1 --quiet \
  --out target/rerun-test --rrd target/rerun-test/run.rrd

echo "== Python environment (.venv, pinned)"
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install -q --disable-pip-version-check -r tests/python/requirements.txt

echo "== FMU (target/fmu/slosh.fmu from the build above: dev profile, rerun feature)"
"$TARGET/slosh" fmu build
echo "== Ship FMU (target/fmu/ship_roll.fmu, for tests/python/test_ship_coupling.py)"
"$TARGET/slosh" fmu build-ship

echo "== Rerun viewer: a Vulkan driver for the headless viewer (tests/python/test_rerun_viewer.py)"
# `rerun --headless` renders with wgpu/Vulkan; without a GPU it needs Mesa's software driver
# (lavapipe, Debian package mesa-vulkan-drivers). Without it the viewer panics at start-up.
# The viewer binary itself links only libc and libudev (libudev1).
if ! ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1 \
  || ! ldconfig -p | grep 'libudev\.so\.1' >/dev/null; then
  if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
  $SUDO apt-get update -q
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
    mesa-vulkan-drivers libvulkan1 libudev1
fi

echo "== Python tests"
# Every artefact and package they need was made or installed above: a skip or an empty
# collection (pytest's exit code 5) is a failure of the suite, not a pass.
.venv/bin/python -m pytest tests/python -q -rs \
  | tee target/pytest.log
if grep -Eq "[0-9]+ skipped" target/pytest.log; then
  echo "error: Python tests were skipped (see above)" >&2
  exit 1
fi
echo "== all tests passed"
