"""The SPlisHSPlasH scene of tools/peers.py is slosh's dam break (cases/dambreak_2d.toml).

Fast: builds the scene dict and the tank OBJ text only; no pysplishsplash, no simulation. The
geometry is read here from the case with tomllib, independently of tools/peers.py.
"""

import importlib.util
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CASE = REPO / "cases" / "dambreak_2d.toml"


@pytest.fixture(scope="module")
def peers():
    spec = importlib.util.spec_from_file_location("peers", REPO / "tools" / "peers.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def case():
    with open(CASE, "rb") as f:
        return tomllib.load(f)


def obj_bounds(text):
    v = [tuple(map(float, ln.split()[1:4])) for ln in text.splitlines() if ln.startswith("v ")]
    return [min(p[k] for p in v) for k in range(3)], [max(p[k] for p in v) for k in range(3)]


@pytest.mark.parametrize("l0", [0.01, 0.005])
def test_scene_is_the_slosh_dam_break(peers, case, l0):
    length, height = case["tank"]["length"], case["tank"]["height"]
    width, col_h = case["fluid"]["column"]["width"], case["fluid"]["column"]["height"]
    assert (length, height, width, col_h) == (1.0, 0.6, 0.25, 0.5)  # the benchmark geometry
    scene = peers.build_scene(case, l0, tank_obj="tank.obj")
    conf = scene["Configuration"]

    assert conf["sim2D"] is True
    assert conf["simulationMethod"] == 4  # DFSPH in SPlisHSPlasH's enum
    assert conf["particleRadius"] == pytest.approx(l0 / 2)
    assert conf["stopAt"] == pytest.approx(case["time"]["end"]) == pytest.approx(0.5)
    assert conf["gravitation"] == [0.0, -9.81, 0.0]
    assert conf["boundaryHandlingMethod"] == 2  # volume maps by default
    assert not any(v for k, v in conf.items() if k.startswith("enable") and k.endswith("Export"))

    # Water: the column, width/l0 x height/l0 particles (slosh's count and volume), its first
    # particle one spacing off the left wall and the floor, the column's right edge at width.
    (x_first, nx), (y_first, ny) = peers.fluid_lattice(scene["FluidBlocks"][0], l0)
    assert (nx, ny) == (round(width / l0), round(col_h / l0))
    assert x_first == pytest.approx(l0) and y_first == pytest.approx(l0)
    assert x_first + (nx - 1) * l0 + l0 / 2 == pytest.approx(width + l0 / 2)
    mat = scene["Materials"][0]
    assert mat["density0"] == 1000.0
    assert mat["viscosityMethod"] == 1 and mat["Standard viscosity"]["viscosity"] == 1e-6

    # The tank: one static wall box, fluid inside, its inside 0..length x 0..height; slosh's tank
    # is open (no roof), so the box's lid is above the tank height.
    (body,) = scene["RigidBodies"]
    assert body["geometryFile"] == "tank.obj"
    assert body["isWall"] is True and body["isDynamic"] is False and body["mapInvert"] is True
    assert body["translation"] == [0.0, 0.0, 0.0] and body["scale"] == [1.0, 1.0, 1.0]
    lo, hi = obj_bounds(peers.box_obj(peers.tank_box(case)))
    assert (lo[0], hi[0], lo[1]) == (0.0, length, 0.0)
    assert case["tank"].get("closed", False) is False
    assert hi[1] == pytest.approx(height + peers.OPEN_TOP_MARGIN) and peers.OPEN_TOP_MARGIN > 0
    assert lo[2] < -2 * l0 and hi[2] > 2 * l0  # z-depth well over the support radius 2 l0


def test_particle_boundary_and_closed_tank(peers, case):
    scene = peers.build_scene(case, 0.01, until=0.2, boundary="particles")
    assert scene["Configuration"]["boundaryHandlingMethod"] == 0
    assert scene["Configuration"]["stopAt"] == 0.2
    closed = {**case, "tank": {**case["tank"], "closed": True}}
    lo, hi = obj_bounds(peers.box_obj(peers.tank_box(closed)))
    assert hi[1] == case["tank"]["height"]


def test_cases_the_scene_cannot_match_are_refused(peers, case):
    for bad in ({**case, "fluid": {"depth": 0.2}}, {**case, "motion": {"kind": "roll"}}):
        with pytest.raises(peers.Failure):
            peers.build_scene(bad, 0.01)
