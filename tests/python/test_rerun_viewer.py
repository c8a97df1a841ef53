"""The Rerun viewer as a user sees it (issue 13): a headless viewer of the pinned wheel
(`rerun --headless`, Mesa's software Vulkan: tests/run-all.sh installs mesa-vulkan-drivers),
fed a short run at rest live (`slosh run --connect … --rrd …`) and by `slosh replay`, and
screenshots through rr.experimental.ViewerClient.save_screenshot, per blueprint view.

Asserted on the pixels: the viewer activates slosh's blueprint (its named views exist: a
screenshot of a view id that is not in the active blueprint never completes), and the tank
view shows the water in the lower part of the tank. A view laid out differently (origin
/tank, as the viewer's heuristic layout does) shows it the right way up too.

SLOSH_BIN (default target/debug/slosh, built with --features slosh-cli/rerun) is the binary.
The tank-view screenshots are kept in target/rerun-viewer/ for a look.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb
import rerun_cli
from PIL import Image

ROOT = Path(__file__).resolve().parents[2]
SLOSH = Path(os.environ.get("SLOSH_BIN", ROOT / "target" / "debug" / "slosh"))
# The native viewer inside the wheel (the `rerun` script is a Python shim around it).
VIEWER = Path(rerun_cli.__file__).parent / "rerun"
KEEP = ROOT / "target" / "rerun-viewer"

# At rest: a closed 0.4 × 0.2 m tank, 5 cm of water, 20 × 5 particles at l0 = 1 cm.
SCENE = """name = "viewer_rest"
l0 = 0.01
[tank]
length = 0.4
height = 0.2
closed = true
[fluid]
depth = 0.05
[time]
end = 1.0
[[probes]]
name = "bottom"
wall = "bottom"
position = 0.2
"""
UNTIL = "0.2"
NAMED_VIEWS = ("Tank", "Probe pressure [Pa]", "Wall load [N/m, N]")
SHOT_TIMEOUT = 20.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# How long a starting viewer may take to listen: 2-8 s on a quiet 2-core machine, but a
# clean-clone CI run on a loaded one (session 9) saw more than 20 s for both viewers.
VIEWER_START_TIMEOUT = 60.0


def wait_for_port(port: int, proc: subprocess.Popen, log: Path,
                  timeout: float = VIEWER_START_TIMEOUT) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            pytest.fail(
                f"the headless viewer exited ({proc.returncode}) before listening; it needs a "
                f"Vulkan driver (Debian: mesa-vulkan-drivers, tests/run-all.sh installs it):\n"
                + log.read_text()[-3000:]
            )
        try:
            socket.create_connection(("127.0.0.1", port), 0.2).close()
            return
        except OSError:
            time.sleep(0.1)
    pytest.fail(f"no viewer on 127.0.0.1:{port} after {timeout} s:\n" + log.read_text()[-3000:])


def viewer_env(tmp: Path) -> dict:
    # A private data directory: no blueprint persisted by an earlier viewer session leaks in.
    return dict(os.environ, XDG_RUNTIME_DIR=str(tmp), XDG_DATA_HOME=str(tmp / "data"))


def stop(proc: subprocess.Popen) -> None:
    """Ends the process group we started (the viewer, or `slosh replay` and its viewer)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def shot(url: str, path: Path, view_id: str | None = None) -> np.ndarray:
    """RGB pixels of a screenshot; fails when the viewer does not deliver one (an unknown
    view id: the call never returns)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.unlink(missing_ok=True)
    errors: list[BaseException] = []

    def take() -> None:
        try:
            rr.experimental.ViewerClient(url).save_screenshot(str(path), view_id=view_id)
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    t = threading.Thread(target=take, daemon=True)
    t.start()
    t.join(SHOT_TIMEOUT)
    assert not t.is_alive(), f"no screenshot of view {view_id} within {SHOT_TIMEOUT} s: not in the viewer's active blueprint"
    assert not errors, errors
    # The viewer writes the file after answering: read it once it decodes completely. A file
    # caught mid-write fails as OSError (truncated), ValueError or SyntaxError (PIL's "broken
    # PNG file" for a chunk header not yet written: seen in CI).
    end = time.monotonic() + 10
    while True:
        try:
            with Image.open(path) as im:
                return np.asarray(im.convert("RGB")).astype(int)
        except (OSError, ValueError, SyntaxError):
            if time.monotonic() > end:
                raise
            time.sleep(0.1)


def run_slosh(tmp: Path, *rerun_args: str) -> Path:
    assert SLOSH.is_file(), f"{SLOSH} not built (cargo build --features slosh-cli/rerun)"
    scene = tmp / "rest.toml"
    scene.write_text(SCENE)
    out = subprocess.run(
        [str(SLOSH), "run", str(scene), "--until", UNTIL, "--quiet", "--out", str(tmp / "out"), *rerun_args],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    return scene


def blueprint_views(rrd: Path) -> dict[str, str]:
    """Display name -> view id of the blueprint in the file."""
    reader = rr.experimental.RrdReader(rrd)
    views: dict[str, str] = {}
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
        path = str(chunk.entity_path)
        if path.startswith("/view/") and path.count("/") == 2:
            batch = chunk.to_record_batch()
            for k, field in enumerate(batch.schema):
                if field.name.endswith(":display_name"):
                    views[batch.column(k).to_pylist()[-1][0]] = path.split("/")[2]
    return views


def fluid_position(img: np.ndarray) -> tuple[float, float, int]:
    """(lowest, highest) fluid pixel position in the tank, 0 = roof, 1 = floor, and the number
    of fluid pixels. The tank is the bounding box of the light-grey wall particles (185 grey,
    shaded); fluid pixels are the Turbo colours (saturated: max − min channel > 60; the
    near-zero pressure of the surface row is dark and not counted)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    grey = (np.abs(r - g) < 12) & (np.abs(g - b) < 12) & (r > 120)
    rows = np.flatnonzero(grey.sum(axis=1) > 20)
    assert rows.size, "no tank walls in the view"
    top, bottom = rows.min(), rows.max()
    cols = np.flatnonzero(grey[top : bottom + 1].sum(axis=0) > 20)
    box = img[top : bottom + 1, cols.min() : cols.max() + 1]
    fluid = (box.max(axis=2) - box.min(axis=2)) > 60
    ys = np.flatnonzero(fluid.any(axis=1))
    assert ys.size, "no fluid in the tank view"
    h = bottom - top
    return ys.min() / h, ys.max() / h, int(fluid.sum())


def assert_upright(img: np.ndarray, what: str) -> None:
    hi, lo, n = fluid_position(img)
    print(f"{what}: fluid from {hi:.3f} to {lo:.3f} of the tank height (0 = roof), {n} px")
    # 5 cm of water in a 20 cm tank with ~3.5 l0 of wall layers on each side: measured
    # 0.70–0.88 upright and 0.12–0.30 upside down; the bound halves the tank.
    assert n > 1000, f"{what}: too few fluid pixels ({n})"
    assert hi > 0.5, f"{what}: fluid reaches {hi:.2f} of the height from the roof: the tank is upside down"


def check_views(url: str, views: dict[str, str], tag: str) -> None:
    assert set(NAMED_VIEWS) <= set(views), views
    for name in NAMED_VIEWS:
        img = shot(url, KEEP / f"{tag}_{name.split()[0].lower()}.png", views[name])
        assert img.std() > 5, f"view {name} is blank"
        if name == "Tank":
            assert_upright(img, f"{tag} Tank view")


@pytest.fixture
def tmp(tmp_path: Path) -> Path:
    return tmp_path


def test_live_stream_activates_the_blueprint_and_shows_the_tank_upright(tmp):
    port = free_port()
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    log = tmp / "viewer.log"
    viewer = subprocess.Popen(
        [str(VIEWER), "--headless", "--bind", "127.0.0.1", "--port", str(port)],
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        env=viewer_env(tmp),
        start_new_session=True,
    )
    try:
        wait_for_port(port, viewer, log)
        rrd = tmp / "live.rrd"
        # One recording to both: the file names the views the viewer was sent.
        run_slosh(tmp, "--connect", url, "--rrd", str(rrd))
        time.sleep(1.0)  # the viewer ingests the last chunks
        full = shot(url, KEEP / "live_full.png")
        assert full.shape[0] > 500
        check_views(url, blueprint_views(rrd), "live")
    finally:
        stop(viewer)


def test_replay_activates_the_blueprint_and_any_layout_shows_the_tank_upright(tmp):
    rrd = tmp / "run.rrd"
    run_slosh(tmp, "--rrd", str(rrd))
    port = free_port()
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    # `slosh replay` starts $RERUN FILE; the wrapper makes that viewer headless on our port.
    wrapper = tmp / "rerun"
    wrapper.write_text(f'#!/bin/sh\nexec "{VIEWER}" --headless --bind 127.0.0.1 --port {port} "$@"\n')
    wrapper.chmod(0o755)
    log = tmp / "replay.log"
    replay = subprocess.Popen(
        [str(SLOSH), "replay", str(rrd)],
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        env=dict(viewer_env(tmp), RERUN=str(wrapper)),
        start_new_session=True,
    )
    try:
        wait_for_port(port, replay, log)
        time.sleep(1.0)  # the file is loaded
        check_views(url, blueprint_views(rrd), "replay")

        # Another layout, as the viewer's heuristics make it: a 2D view with origin /tank.
        rec_id = rr.experimental.RrdReader(rrd).recordings()[0].recording_id
        rec = rr.RecordingStream("slosh", recording_id=rec_id)
        rec.connect_grpc(url)
        heuristic = rrb.Spatial2DView(name="at /tank", origin="/tank")
        rec.send_blueprint(rrb.Blueprint(heuristic), make_active=True)
        rec.flush()
        time.sleep(1.0)
        img = shot(url, KEEP / "replay_origin_tank.png", str(heuristic.id))
        rec.disconnect()
        assert_upright(img, "view with origin /tank")
    finally:
        stop(replay)
