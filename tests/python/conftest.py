"""Shared fixtures of the Python tests: where the built artefacts are.

tests/run-all.sh builds them first (cargo test builds libslosh_ffi.so and the slosh binary;
`cargo run -- fmu build` packages target/fmu/slosh.fmu). SLOSH_FMU and CARGO_TARGET_DIR
point elsewhere when set.
"""

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _target() -> Path:
    return Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target")) / "debug"


def _need(path: Path, how: str) -> Path:
    if not path.exists():
        pytest.fail(f"{path} is missing: {how} (tests/run-all.sh does it)")
    return path


@pytest.fixture(scope="session")
def fmu_path() -> Path:
    p = Path(os.environ.get("SLOSH_FMU", REPO / "target" / "fmu" / "slosh.fmu"))
    return _need(p, "build it with `cargo run -- fmu build`")


@pytest.fixture(scope="session")
def libslosh() -> Path:
    return _need(_target() / "libslosh_ffi.so", "build it with `cargo build`")


@pytest.fixture(scope="session")
def slosh_bin() -> Path:
    return _need(_target() / "slosh", "build it with `cargo build`")
