#!/usr/bin/env bash
# The FMU with a binary for an old glibc: `bash tools/build-fmu-portable.sh [OUT.fmu]`
# (default target/fmu/slosh-portable.fmu).
#
# The ordinary build links against this machine's glibc and needs its newest symbol versions
# (2.35 here), so it does not load on RHEL 8/9, Ubuntu 20.04 or Debian 11. This script links
# libslosh_ffi.so with `cargo zigbuild` against glibc $GLIBC (default 2.17: RHEL/CentOS 7 and
# every later distribution), checks with `objdump -T` that no symbol needs a newer GLIBC_
# version (it fails otherwise), and packages it with `slosh fmu build --lib`.
#
# - Zig and cargo-zigbuild come from PyPI, pinned, into their own venv ($ZIG_VENV, default
#   target/zig-venv); nothing is installed system-wide.
# - Everything is built in release, in its own target folder ($PORTABLE_TARGET_DIR, default
#   target/portable), so it never replaces what `cargo build` left in target/.
# - Set CARGO_BUILD_JOBS to limit the build's parallel jobs (e.g. 1 on a shared machine).
# - When the test venv exists (.venv, from tests/run-all.sh), the FMU is also simulated for
#   0.1 s with fmpy as a smoke test of the built binary.
set -euo pipefail
cd "$(dirname "$0")/.."

GLIBC="${GLIBC:-2.17}"
ZIGLANG_VERSION=0.17.0
CARGO_ZIGBUILD_VERSION=0.24.0
TRIPLE=x86_64-unknown-linux-gnu
VENV="${ZIG_VENV:-target/zig-venv}"
export CARGO_TARGET_DIR="${PORTABLE_TARGET_DIR:-target/portable}"
OUT="${1:-target/fmu/slosh-portable.fmu}"
start=$SECONDS

for tool in python3 cargo objdump; do
  command -v "$tool" >/dev/null || { echo "build-fmu-portable: needs $tool on the PATH" >&2; exit 1; }
done

echo "== Zig $ZIGLANG_VERSION and cargo-zigbuild $CARGO_ZIGBUILD_VERSION in $VENV"
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install -q --disable-pip-version-check \
  "ziglang==$ZIGLANG_VERSION" "cargo-zigbuild==$CARGO_ZIGBUILD_VERSION"
# cargo-zigbuild finds zig as `python3 -m ziglang` of the venv first on the PATH.
export PATH="$(cd "$VENV/bin" && pwd):$PATH"

echo "== slosh CLI (packaging tool) and libslosh_ffi.so for $TRIPLE, glibc $GLIBC (release, $CARGO_TARGET_DIR)"
# One build for the same target: the CLI depends on slosh-ffi, so the cdylib and the CLI
# share every compiled crate (with the workspace's unified features, as `cargo build
# --workspace` and tests/run-all.sh build the FMU); two builds would compile the solver twice.
cargo zigbuild --release --locked -p slosh-ffi -p slosh-cli --target "$TRIPLE.$GLIBC"
BUILT="$CARGO_TARGET_DIR/$TRIPLE/release"
SO="$BUILT/portable-glibc-$GLIBC.so"
cp "$BUILT/libslosh_ffi.so" "$SO"

echo "== GLIBC symbol versions of $SO (objdump -T)"
versions=$(objdump -T "$SO" | grep -o 'GLIBC_[0-9][0-9.]*' | sed 's/^GLIBC_//' | sort -u -V)
newest=$(printf '%s\n' "$versions" | tail -n 1)
echo "versions needed: $(printf '%s ' $versions)"
echo "libraries needed: $(objdump -p "$SO" | awk '/NEEDED/ {printf "%s ", $2}')"
if [ -z "$newest" ]; then
  echo "build-fmu-portable: objdump -T found no GLIBC_ symbol versions in $SO" >&2
  exit 1
fi
if [ "$(printf '%s\n%s\n' "$GLIBC" "$newest" | sort -V | tail -n 1)" != "$GLIBC" ]; then
  echo "build-fmu-portable: $SO needs GLIBC_$newest, newer than the baseline $GLIBC:" >&2
  objdump -T "$SO" | grep -F "GLIBC_$newest" >&2
  exit 1
fi
echo "newest: GLIBC_$newest (baseline $GLIBC): ok"

echo "== FMU $OUT"
"$BUILT/slosh" fmu build --lib "$SO" --output "$OUT"

if [ -x .venv/bin/fmpy ]; then
  echo "== fmpy: simulate $OUT for 0.1 s"
  smoke="$CARGO_TARGET_DIR/fmpy-smoke.csv"
  .venv/bin/fmpy simulate "$OUT" --stop-time 0.1 --output-interval 0.01 --output-file "$smoke"
  tail -n 1 "$smoke"
fi
echo "build-fmu-portable: $OUT (binary for glibc >= $newest) in $((SECONDS - start)) s"
