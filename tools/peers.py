"""Peer benchmark: slosh against SPlisHSPlasH's DFSPH on the same 2D dam break.

    python3 tools/peers.py [--rounds 3] [--l0 0.005] [--slosh PATH] [--until 0.5] [--venv DIR]
                           [--dfsph-boundary volume-map|particles] [--slosh-scene SCENE]

The case is cases/dambreak_2d.toml (read here with tomllib): a 0.25 m x 0.5 m water column
against the left wall of a 1.0 m x 0.6 m tank, gravity 9.81 m/s^2, to t = 0.5 s.

- SPlisHSPlasH: the PyPI wheel pysplishsplash (pinned below) in a virtualenv of its own
  (default slosh-out/peers-venv, git-ignored), made with Python 3.11 on first use. The
  simulation runs in a child process of that venv's python (this same file, `--child`), with
  OMP_NUM_THREADS=1 and the system libGLdispatch.so.0 preloaded RTLD_GLOBAL before
  `import pysplishsplash` (without it the headless import segfaults). The scene is a JSON file
  written by build_scene(): 2D, DFSPH, particle spacing 2 * particleRadius = l0, slosh's
  particle count and water volume (the lattice one spacing off the walls), the tank as a static
  wall box with a volume-map boundary (or boundary particles), water's viscosity, no output.
- slosh: `SLOSH run cases/dambreak_2d.toml --l0 L0 --threads 1 --quiet --out ...`, figures from
  its summary.json.

The two alternate (slosh, DFSPH, slosh, DFSPH, ...) for --rounds rounds; a table per round,
then the medians. What is timed: slosh's wall_seconds (its own figure for the run); DFSPH: the
loop `while base.timeStepNoGUI()` from t = 0 to stopAt, with perf_counter, after the import, the
scene load, the boundary (volume map or particle sampling) set-up and one warm-up step that is
undone by SPlisHSPlasH's own reset() (so all steps from t = 0 are timed, and nothing else).
"""

import argparse
import ctypes
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CASE = REPO / "cases" / "dambreak_2d.toml"
DEFAULT_SLOSH = str(REPO / "target" / "release" / "slosh")  # cargo build --release
DEFAULT_VENV = REPO / "slosh-out" / "peers-venv"
OUT = REPO / "slosh-out" / "peers"

# The wheel and the numpy it runs with (numpy is the wheel's only requirement, unpinned there).
PINS = ["pysplishsplash==2.19.0", "numpy==2.4.6"]
VENV_PYTHON = "python3.11"

# System libraries the wheel's extension links (Debian package that ships each).
SYSTEM_LIBS = [
    ("libGLdispatch.so.0", "libglvnd0 (a dependency of libgl1)"),
    ("libGL.so.1", "libgl1"),
    ("libX11.so.6", "libx11-6"),
    ("libXext.so.6", "libxext6"),
]
APT_HINT = "apt-get install libgl1 libx11-6 libxext6"

# SPlisHSPlasH enums (doc/file_format.md of SPlisHSPlasH, Simulation.h).
SIMULATION_METHOD_DFSPH = 4
BOUNDARY_AKINCI2012 = 0  # boundary particles
BOUNDARY_BENDER2019 = 2  # volume maps (SPlisHSPlasH's default)
VISCOSITY_STANDARD = 1

# Exit codes of the child, so the parent can say what went wrong.
CHILD_NO_LIB, CHILD_IMPORT, CHILD_SIM = 3, 4, 5


class Failure(Exception):
    """An expected failure: printed as one message, exit status 1, no traceback."""


# ---------------------------------------------------------------------------------------------
# The scene


def read_case(path=CASE):
    """The slosh case as a dict (tomllib: Python 3.11+)."""
    try:
        import tomllib
    except ImportError as e:
        raise Failure("reading %s needs Python 3.11+ (tomllib)" % path) from e
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except (OSError, ValueError) as e:
        raise Failure("cannot read the case %s: %s" % (path, e)) from e


def case_params(case):
    """What the DFSPH scene takes from a slosh dam-break case (a dict from read_case).

    Raises Failure for what the scene cannot reproduce (a fill depth, tank motion, gravity that
    varies in time).
    """
    tank, fluid = case.get("tank", {}), case.get("fluid", {})
    col = fluid.get("column")
    if not col or "depth" in fluid:
        raise Failure("the case is not a dam break (fluid.column): the DFSPH scene cannot match it")
    if case.get("motion"):
        raise Failure("the case moves the tank ([motion]): the DFSPH scene does not reproduce it")
    gravity = case.get("gravity", {})
    if gravity.get("amplitude", 0.0):
        raise Failure("the case's gravity varies in time: the DFSPH scene does not reproduce it")
    return {
        "length": float(tank["length"]),
        "height": float(tank["height"]),
        "closed": bool(tank.get("closed", False)),
        "width": float(col["width"]),
        "column_height": float(col["height"]),
        "density": float(fluid.get("density", 1000.0)),
        "viscosity": float(fluid.get("viscosity", 1.0e-6)),  # kinematic [m^2/s], slosh's default
        "g": float(gravity.get("g", 9.81)),
        "end": float(case["time"]["end"]),
    }


# slosh's open tank (tank.closed = false) has no roof, and it keeps fluid particles within
# 0 <= x <= length at any height (src/sim/checks.rs): side walls without end. The DFSPH box's lid
# is put this far above the tank height, out of the run-up jet's reach by t = 0.5 s (the jet tip
# is at about 0.85 m then; the child reports the highest fluid particle at the end).
OPEN_TOP_MARGIN = 0.6


def tank_box(case):
    """(xmin, ymin, zmin, xmax, ymax, zmax) of the SPlisHSPlasH wall box: the tank's inside.

    x, y: the tank, 0 <= x <= length, 0 <= y <= height (+ OPEN_TOP_MARGIN for an open tank).
    z: -0.5 .. 0.5, any depth well over the support radius does (2D: particles stay at z = 0).
    """
    c = case_params(case)
    top = c["height"] + (0.0 if c["closed"] else OPEN_TOP_MARGIN)
    return (0.0, 0.0, -0.5, c["length"], top, 0.5)


def box_obj(box):
    """A closed box as Wavefront OBJ text (8 vertices, 12 triangles, outward normals)."""
    x0, y0, z0, x1, y1, z1 = box
    v = [(x, y, z) for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)]  # index = 4i + 2j + k
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    lines = ["# tank box written by tools/peers.py"]
    lines += ["v %.9g %.9g %.9g" % p for p in v]
    for a, b, c, d in quads:
        lines.append("f %d %d %d" % (a + 1, b + 1, c + 1))
        lines.append("f %d %d %d" % (a + 1, c + 1, d + 1))
    return "\n".join(lines) + "\n"


def fluid_lattice(block, l0):
    """SPlisHSPlasH's regular FluidBlock sampling (denseMode 0, 2D) of a block: per axis the first
    particle centre and the count (SimulatorBase::createFluidBlocks: centres at start + 2r + k 2r,
    round(extent / 2r) - 1 of them)."""
    return [(block["start"][k] + l0, int(round((block["end"][k] - block["start"][k]) / l0)) - 1)
            for k in (0, 1)]


def build_scene(case, l0, until=None, tank_obj="tank.obj", boundary="volume-map"):
    """The SPlisHSPlasH scene (a dict for json.dump) of the slosh dam-break case at spacing l0.

    Fluid: slosh's lattice, width/l0 x height/l0 particles at spacing l0 (the same count and
    volume), set one spacing off the left wall and the floor (x = l0, 2 l0, ..., width): the
    distance of slosh's first fluid particles to its first wall particles, and SPlisHSPlasH's own
    convention (a FluidBlock's particles start 2r inside its box). At r = l0/2 from the walls
    (slosh's cell centres) the volume-map boundary blows the first steps up (50 m/s).
    """
    c = case_params(case)
    until = c["end"] if until is None else float(until)
    r = l0 / 2.0
    h = 4.0 * r  # SPlisHSPlasH's support radius
    nx, ny = round(c["width"] / l0), round(c["column_height"] / l0)
    start = [0.0, 0.0, -1.0]  # first centres at start + l0
    end_ = [(nx + 1) * l0, (ny + 1) * l0, 1.0]  # round(extent / l0) - 1 = n centres
    x0, y0, z0, x1, y1, z1 = tank_box(case)
    # volume map grid over SPlisHSPlasH's map domain (the box grown by 8 h on each side), cells
    # of about 1.5 h (its example scenes use 1.4 h to 1.9 h); the map is constant in z near z = 0,
    # so 4 cells do there.
    cell = 1.5 * h
    res = [int(-(-((x1 - x0) + 16 * h) // cell)), int(-(-((y1 - y0) + 16 * h) // cell)), 4]
    if boundary == "volume-map":
        method = BOUNDARY_BENDER2019
    elif boundary == "particles":
        method = BOUNDARY_AKINCI2012
    else:
        raise Failure("unknown DFSPH boundary %r (volume-map or particles)" % boundary)
    return {
        "Configuration": {
            "pause": False,
            "stopAt": until,
            "sim2D": True,
            "particleRadius": r,
            "simulationMethod": SIMULATION_METHOD_DFSPH,
            "boundaryHandlingMethod": method,
            "gravitation": [0.0, -c["g"], 0.0],
            # SPlisHSPlasH's defaults, written out: adaptive CFL time step.
            "timeStepSize": 0.001,
            "cflMethod": 1,
            "cflFactor": 0.5,
            "cflMinTimeStepSize": 0.0001,
            "cflMaxTimeStepSize": 0.005,
            "enableZSort": True,
            # No output of any kind.
            "enablePartioExport": False,
            "enableVTKExport": False,
            "enableRigidBodyExport": False,
            "enableRigidBodyVTKExport": False,
            "enableStateExport": False,
            "DFSPH": {  # SPlisHSPlasH's defaults (errors in percent)
                "minIterations": 2,
                "maxIterations": 100,
                "maxError": 0.01,
                "maxIterationsV": 100,
                "maxErrorV": 0.1,
                "enableDivergenceSolver": True,
            },
        },
        "Materials": [
            {
                "id": "Fluid",
                "density0": c["density"],
                # Water as in slosh: kinematic viscosity (1e-6 m^2/s) through SPlisHSPlasH's
                # "Standard" (Morris-type, kinematic) viscosity, none against the walls; no
                # vorticity, surface tension, drag or XSPH.
                "viscosityMethod": VISCOSITY_STANDARD,
                "Standard viscosity": {"viscosity": c["viscosity"], "viscosityBoundary": 0.0},
                "vorticityMethod": 0,
                "surfaceTensionMethod": 0,
                "dragMethod": 0,
                "elasticityMethod": 0,
                "XSPH": {"xsph": 0.0, "xsphBoundary": 0.0},
            }
        ],
        "RigidBodies": [
            {
                "geometryFile": str(tank_obj),
                "translation": [0.0, 0.0, 0.0],
                "rotationAxis": [0.0, 0.0, 1.0],
                "rotationAngle": 0.0,
                "scale": [1.0, 1.0, 1.0],
                "isDynamic": False,
                "isWall": True,
                "mapInvert": True,  # the fluid is inside the box
                "mapThickness": 0.0,
                "mapResolution": res,
            }
        ],
        "FluidBlocks": [
            {
                "id": "Fluid",
                "denseMode": 0,
                "start": start,
                "end": end_,
                "translation": [0.0, 0.0, 0.0],
                "scale": [1.0, 1.0, 1.0],
            }
        ],
    }


def write_scene(case, l0, until, folder, boundary):
    """scene.json and tank.obj in folder (SPlisHSPlasH writes its volume map to folder/Cache, but
    in 2D it builds the map anew in every run: its mesh checksum is skipped for 2D scenes)."""
    folder.mkdir(parents=True, exist_ok=True)
    obj = folder / "tank.obj"
    obj.write_text(box_obj(tank_box(case)))
    scene = folder / "scene.json"
    scene.write_text(json.dumps(build_scene(case, l0, until, obj.resolve(), boundary), indent=1))
    return scene


# ---------------------------------------------------------------------------------------------
# The child: runs inside the venv, imports pysplishsplash, runs the scene, writes a JSON result.


def find_system_lib(soname):
    """Load a system library by soname (RTLD_GLOBAL); None when it cannot be loaded."""
    try:
        return ctypes.CDLL(soname, mode=ctypes.RTLD_GLOBAL)
    except OSError:
        return None


def child(scene, out_dir, result_path):
    for soname, package in SYSTEM_LIBS:
        if find_system_lib(soname) is None:  # libGLdispatch first: preloaded RTLD_GLOBAL
            print("peers: %s cannot be loaded: install the Debian package %s (%s)"
                  % (soname, package, APT_HINT), file=sys.stderr)
            return CHILD_NO_LIB
    try:
        import numpy as np
        import pysplishsplash as sph
    except Exception as e:  # noqa: BLE001 - any import failure is reported the same way
        print("peers: import pysplishsplash failed: %s" % e, file=sys.stderr)
        return CHILD_IMPORT
    try:
        result = child_run(sph, np, scene, out_dir)
    except Exception as e:  # noqa: BLE001 - a binding error, reported as the child's failure
        print("peers: the DFSPH simulation failed: %s: %s" % (type(e).__name__, e), file=sys.stderr)
        return CHILD_SIM
    Path(result_path).write_text(json.dumps(result, indent=1))
    return 0


def child_run(sph, np, scene, out_dir):
    until = json.loads(Path(scene).read_text())["Configuration"]["stopAt"]
    t_start = time.perf_counter()
    base = sph.Exec.SimulatorBase()
    # stopAt 1e-6 s makes runSimulation() below SPlisHSPlasH's deferred init and a single step.
    base.init(sceneFile=str(scene), useCache=True, outputDir=str(out_dir), initialPause=False,
              useGui=False, stopAt=1e-6)
    base.initSimulation()
    base.runSimulation()  # boundary data (volume map / boundary particles) + one warm-up step
    base.reset()  # SPlisHSPlasH's reset: t = 0, the initial particles, counters and timers zeroed
    sim = sph.Simulation.getCurrent()
    tm = sph.TimeManager.getCurrent()
    if tm.getTime() != 0.0:
        raise RuntimeError("reset() left t = %g" % tm.getTime())
    base.setValueFloat(base.STOP_AT, float(until))
    setup = time.perf_counter() - t_start

    # The timed part: the simulation loop alone.
    steps = 0
    t0 = time.perf_counter()
    while base.timeStepNoGUI():
        steps += 1
    wall = time.perf_counter() - t0

    fm = sim.getFluidModel(0)
    n_fluid = fm.numActiveParticles()
    n_boundary = 0
    bmethod = int(sim.getBoundaryHandlingMethod())
    if bmethod == BOUNDARY_AKINCI2012:
        for i in range(sim.numberOfBoundaryModels()):
            n_boundary += sim.getBoundaryModel(i).numberOfParticles()
    pos = np.array([fm.getPosition(i) for i in range(n_fluid)])
    counts = {name: c.sum / c.numberOfCalls
              for name, c in sph.Utilities.Counting.m_averageCounts.items() if c.numberOfCalls}
    simstep = next((t for t in sph.Utilities.Timing.m_averageTimes.values() if t.name == "SimStep"),
                   None)  # SPlisHSPlasH's own timer of its step [ms]
    threads = int(next(ln.split()[1] for ln in open("/proc/self/status") if ln.startswith("Threads:")))
    omp_max = None
    for lib in sorted((Path(sph.__file__).parent / "pysplishsplash.libs").glob("libgomp*.so*")):
        omp_max = ctypes.CDLL(str(lib)).omp_get_max_threads()
    result = {
        "wall_seconds": wall,
        "setup_seconds": setup,
        "simstep_timer_seconds": simstep.totalTime / 1000.0 if simstep else None,
        "steps": steps,
        "t_end": tm.getTime(),
        "particles_fluid": n_fluid,
        "particles_boundary": n_boundary,
        "boundary_method": bmethod,
        "is_2d": bool(sim.is2DSimulation()),
        "simulation_method": int(sim.getSimulationMethod()),
        "particle_radius": sim.getParticleRadius(),
        "support_radius": sim.getSupportRadius(),
        "kernel": int(sim.getKernel()),
        "real_dtype": str(np.asarray(fm.getPosition(0)).dtype),
        "mean_dt": tm.getTime() / steps if steps else None,
        "pressure_iterations_mean": counts.get("DFSPH - iterations"),
        "divergence_iterations_mean": counts.get("DFSPH - iterationsV"),
        "threads_in_process": threads,
        "omp_max_threads": omp_max,
        "fluid_x_range": [float(pos[:, 0].min()), float(pos[:, 0].max())],
        "fluid_y_range": [float(pos[:, 1].min()), float(pos[:, 1].max())],
    }
    base.cleanup()
    return result


# ---------------------------------------------------------------------------------------------
# The parent


def run(cmd, **kw):
    try:
        return subprocess.run(cmd, **kw)
    except OSError as e:
        raise Failure("cannot run %s: %s" % (cmd[0], e)) from e


def check_system_libs():
    for soname, package in SYSTEM_LIBS:
        if find_system_lib(soname) is None:
            raise Failure("%s cannot be loaded: install the Debian package %s (%s)"
                          % (soname, package, APT_HINT))


def ensure_venv(venv):
    """The venv's python, with PINS installed (a marker file records a finished install)."""
    py = venv / "bin" / "python"
    marker = venv / "peers-pins.txt"
    if not py.exists():
        base = shutil.which(VENV_PYTHON)
        if base is None:
            raise Failure("%s is not on PATH: the venv needs Python 3.11" % VENV_PYTHON)
        print("peers: creating the venv %s (%s)" % (venv, base), flush=True)
        p = run([base, "-m", "venv", str(venv)], capture_output=True, text=True)
        if p.returncode != 0:
            raise Failure("creating the venv %s failed:\n%s" % (venv, (p.stderr or p.stdout).strip()))
    if marker.exists() and marker.read_text().split() == PINS:
        return py
    print("peers: installing %s into %s" % (" ".join(PINS), venv), flush=True)
    p = run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check"] + PINS,
            capture_output=True, text=True)
    if p.returncode != 0:
        tail = "\n".join((p.stderr or p.stdout).strip().splitlines()[-15:])
        raise Failure("pip could not install %s into %s:\n%s" % (" ".join(PINS), venv, tail))
    marker.write_text("\n".join(PINS) + "\n")
    return py


def run_dfsph(py, scene, rnd):
    folder = OUT / ("dfsph_r%d" % rnd)
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    result = folder / "result.json"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    with open(folder / "child.log", "w") as log:
        p = run([str(py), str(Path(__file__).resolve()), "--child", str(scene), str(folder),
                 str(result)], cwd=folder, env=env, stdout=log, stderr=subprocess.PIPE, text=True)
    err = (p.stderr or "").strip()
    if p.returncode != 0:
        if p.returncode in (CHILD_NO_LIB, CHILD_IMPORT, CHILD_SIM) and err:
            raise Failure(err.splitlines()[-1].removeprefix("peers: "))
        how = ("killed by signal %d" % -p.returncode) if p.returncode < 0 else ("exit %d" % p.returncode)
        if p.returncode == -11:
            how += ", a segfault inside SPlisHSPlasH: a scene it cannot read, or a missing preload"
        raise Failure("the DFSPH child failed (%s); its output: %s\n%s"
                      % (how, folder / "child.log", "\n".join(err.splitlines()[-15:])))
    if not result.exists():
        raise Failure("the DFSPH child wrote no result (%s)" % (folder / "child.log"))
    r = json.loads(result.read_text())
    if r["steps"] == 0 or r["t_end"] <= 0:
        raise Failure("the DFSPH run made no step (%s)" % (folder / "child.log"))
    r["particles_total"] = r["particles_fluid"] + r["particles_boundary"]
    return r


def run_slosh(slosh, l0, until, rnd, scene=None):
    out = OUT / ("slosh_r%d" % rnd)
    if out.exists():
        shutil.rmtree(out)
    scene = str(CASE.relative_to(REPO)) if scene is None else str(Path(scene).resolve())
    cmd = [slosh, "run", scene, "--l0", repr(l0), "--threads", "1", "--quiet",
           "--until", repr(until), "--out", str(out.relative_to(REPO))]
    p = run(cmd, cwd=REPO, capture_output=True, text=True)
    if p.returncode != 0:
        tail = "\n".join((p.stderr or p.stdout).strip().splitlines()[-15:])
        raise Failure("slosh failed (exit %d): %s\n%s" % (p.returncode, " ".join(cmd), tail))
    try:
        s = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError) as e:
        raise Failure("cannot read slosh's summary.json in %s: %s" % (out, e)) from e
    if s.get("status") != "ok":
        raise Failure("slosh's run ended with status %r (%s)" % (s.get("status"), out))
    return s


def row(name, wall, t_end, steps, n_fluid, n_total):
    return {
        "code": name,
        "wall": wall,
        "per_sim_s": wall / t_end,
        "steps": steps,
        "fluid": n_fluid,
        "total": n_total,
        "us_all": 1e6 * wall / (steps * n_total),
        "us_fluid": 1e6 * wall / (steps * n_fluid),
    }


HEAD = "%-6s %9s %9s %7s %7s %7s %10s %10s" % (
    "code", "wall s", "s/sim-s", "steps", "fluid", "all", "us/p-step", "us/fp-step")


def fmt(r):
    return "%-6s %9.2f %9.2f %7d %7d %7d %10.3f %10.3f" % (
        r["code"], r["wall"], r["per_sim_s"], r["steps"], r["fluid"], r["total"], r["us_all"],
        r["us_fluid"])


def load():
    return "%.2f %.2f %.2f" % os.getloadavg()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--l0", type=float, default=0.005)
    ap.add_argument("--slosh", default=DEFAULT_SLOSH)
    ap.add_argument("--until", type=float, default=None, help="end time (default: the case's)")
    ap.add_argument("--venv", type=Path, default=DEFAULT_VENV)
    ap.add_argument("--slosh-scene", default=None,
                    help="the scene slosh runs (default cases/dambreak_2d.toml): a variant of the "
                         "same dam break with other [time] or [solver] settings, e.g. courant = 0.5")
    ap.add_argument("--dfsph-boundary", choices=["volume-map", "particles"], default="volume-map")
    ap.add_argument("--child", nargs=3, metavar=("SCENE", "OUT", "RESULT"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        return child(*a.child)

    print("peers: load average at start: %s (%d cores)" % (load(), os.cpu_count()), flush=True)
    if a.rounds < 1 or a.l0 <= 0:
        raise Failure("--rounds must be >= 1 and --l0 > 0")
    slosh = a.slosh
    if not (os.path.isfile(slosh) and os.access(slosh, os.X_OK)):
        raise Failure("the slosh binary %s is missing or not executable (--slosh PATH)" % slosh)
    case = read_case()
    until = case_params(case)["end"] if a.until is None else a.until
    if a.slosh_scene is not None and not os.path.isfile(a.slosh_scene):
        raise Failure("--slosh-scene %s: no such file" % a.slosh_scene)
    check_system_libs()
    py = ensure_venv(a.venv.resolve())
    OUT.mkdir(parents=True, exist_ok=True)
    scene_dir = OUT / "dfsph_scene"
    if scene_dir.exists():
        shutil.rmtree(scene_dir)
    scene = write_scene(case, a.l0, until, scene_dir, a.dfsph_boundary)
    print("peers: case %s, l0 = %g m, to t = %g s, %d round(s), one thread each; slosh %s "
          "(scene %s); DFSPH %s (boundary: %s)"
          % (CASE.relative_to(REPO), a.l0, until, a.rounds, slosh,
             a.slosh_scene or CASE.relative_to(REPO), PINS[0], a.dfsph_boundary), flush=True)

    rounds = []
    for k in range(1, a.rounds + 1):
        ls = load()
        s = run_slosh(slosh, a.l0, until, k, a.slosh_scene)
        ld = load()
        d = run_dfsph(py, scene, k)
        rs = row("slosh", s["wall_seconds"], s["t_end"], s["steps"], s["particles_fluid"],
                 s["particles_total"])
        rd = row("DFSPH", d["wall_seconds"], d["t_end"], d["steps"], d["particles_fluid"],
                 d["particles_total"])
        rounds.append((rs, rd, s, d))
        print("\nround %d (load before slosh %s, before DFSPH %s)" % (k, ls, ld))
        print(HEAD)
        print(fmt(rs))
        print(fmt(rd))
        print("ratio slosh/DFSPH of s/sim-s: %.2f" % (rs["per_sim_s"] / rd["per_sim_s"]), flush=True)

    d = rounds[-1][3]
    s = rounds[-1][2]
    print("\nmedians over %d round(s)" % len(rounds))
    print(HEAD)
    for i in (0, 1):
        rs = [r[i] for r in rounds]
        m = {key: statistics.median(r[key] for r in rs) for key in rs[0] if key != "code"}
        m["code"] = rs[0]["code"]
        print(fmt(m))
    ratio = statistics.median(r[0]["per_sim_s"] / r[1]["per_sim_s"] for r in rounds)
    print("ratio slosh/DFSPH of s/sim-s (median of the rounds' ratios): %.2f" % ratio)
    print("\nslosh (last round): t_end %.6g s, mean dt %.3g s, PPE (%s) iterations/step %.1f, "
          "%d particles of which %d fluid, variant %s, %s thread(s)"
          % (s["t_end"], s["mean_dt"], s.get("ppe_solver"), s["ppe_iterations_mean"],
             s["particles_total"], s["particles_fluid"], s.get("variant"), s.get("threads")))
    bnd = ("volume map (Bender 2019), no boundary particles"
           if d["boundary_method"] == BOUNDARY_BENDER2019
           else "%d boundary particles (Akinci 2012)" % d["particles_boundary"])
    print("DFSPH (last round): t_end %.6g s, mean dt %.3g s, pressure/divergence iterations per "
          "step %.2f/%.2f, boundary %s, 2D %s, reals %s, support radius %g m, threads in the "
          "process %d (omp_get_max_threads %s)"
          % (d["t_end"], d["mean_dt"], d["pressure_iterations_mean"] or 0,
             d["divergence_iterations_mean"] or 0, bnd, d["is_2d"], d["real_dtype"],
             d["support_radius"], d["threads_in_process"], d["omp_max_threads"]))
    print("DFSPH timing: loop %.2f s by perf_counter, %s s by SPlisHSPlasH's SimStep timer; set-up "
          "before the loop (not timed) %s s"
          % (d["wall_seconds"], "%.2f" % d["simstep_timer_seconds"] if d["simstep_timer_seconds"]
             else "?", " / ".join("%.1f" % r[3]["setup_seconds"] for r in rounds)))
    top = tank_box(case)[4]
    print("DFSPH fluid at the end: x %.3f..%.3f m, y %.3f..%.3f m (box lid at y = %g m)"
          % (*d["fluid_x_range"], *d["fluid_y_range"], top))
    if d["fluid_y_range"][1] > top - 2 * d["support_radius"]:
        print("peers: warning: DFSPH fluid reached the box lid (y = %g m), which slosh's open tank "
              "does not have" % top)
    print("peers: load average at end: %s" % load())
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except Failure as e:
        print("peers: error: %s" % e, file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        sys.exit(130)
