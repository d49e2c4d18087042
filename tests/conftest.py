"""Shared fixtures: the tests' own cache, the shipped models, and results built once for the whole run.

The suite runs in parallel (pytest-xdist, ``-n auto`` in pyproject.toml). Its workers share one cache of compiled
functions, derivations, premises and certificates, kept between runs in ``.cache/tests`` (never the user's own
cache; ``$EXO_DESIGN_TEST_CACHE`` moves it): every entry is content-keyed (:mod:`exo_design.cache`), so a warm
run finds what it needs and an edit of the code recomputes what depends on it. What is expensive and not a cache
entry (the executed notebooks, a docs build) is built once per run by :func:`once`, whichever worker asks first.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

# One BLAS thread per process. The suite already runs a worker per core (pytest-xdist), and every worker starts
# subprocesses (the CLI, notebook kernels, Dask workers): a second OpenBLAS thread per process only contends for the
# same cores, and its spinning cost a fifth of the suite's CPU time (measured: a 77-test slice, 69-79 s against
# 59-60 s). Set before numpy loads OpenBLAS here, inherited by the subprocesses; threadpoolctl caps a library that a
# plugin loaded first. A thread count already in the environment is kept.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

threadpool_limits(int(os.environ["OPENBLAS_NUM_THREADS"]))

settings.register_profile("exo", deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("exo")

REPO = Path(__file__).resolve().parents[1]
#: A scenario's start at the clinical rest pose with the clinical supervisor (TOML; the wearer's tests' scenarios).
REST_START = """[initial]
q = [0.0, 0.3, 0.6, 0.0, 0.0]
[supervisor]
kind = "tracking"
adaptation = true
bound = 0.02
eps_min = 0.01
"""

#: The clinical requirements' largest donning offset (rad per joint).
DONNING = 0.02


def worst_donned_clinical():
    """The clinical scenario donned with the offset that lengthens its first move most (DONNING against each joint's
    step), its measured start resolved: the reference the premises' per-joint rate, acceleration and jerk bounds
    must hold (their closed forms take |Delta_i| + DONNING)."""
    import dataclasses

    from exo_design.sim.scenario import load_scenario
    from exo_design.sim.start import resolve_start

    sc = load_scenario("clinical")
    step = np.subtract(sc.reference.waypoints[1], sc.reference.waypoints[0])
    return resolve_start(dataclasses.replace(sc, q0=tuple(np.asarray(sc.q0) - DONNING * np.sign(step))))


# Point the cache at the tests' own folder (set before any model is built; subprocesses inherit it).
_CACHE = Path(os.environ.get("EXO_DESIGN_TEST_CACHE") or REPO / ".cache" / "tests")
os.environ["EXO_DESIGN_CACHE"] = str(_CACHE)
STALE_DAYS = 14  # entries of the tests' cache untouched for this long are removed at the start of a run


def pytest_sessionstart(session):
    """Prune the tests' cache of entries no run has used for :data:`STALE_DAYS` (on the controller only)."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        return
    cutoff = time.time() - STALE_DAYS * 86400
    for path in _CACHE.rglob("*") if _CACHE.is_dir() else ():
        with contextlib.suppress(OSError):
            if path.is_file() and max(path.stat().st_atime, path.stat().st_mtime) < cutoff:
                path.unlink()


#: The modules whose tests take longest (tens of seconds each: notebooks, guides, tunes, hundred-run campaigns), run
#: first: the two workers then end on short tests, not one of them alone on a minute-long one.
HEAVY_FIRST = ("test_notebooks.py", "test_docs.py", "test_guarantee.py", "test_specification.py", "test_certify.py")
#: Long modules that need none of the clinical premises and moving-equilibrium bounds the notebooks derive first.
#: With two workers, xdist's worksteal hands the first half of the order to one worker and the second half to the
#: other: the second half starts with these, so the other worker is not waiting on the same derivation (in a cold run
#: the two waited some 20 s on each other's).
HEAVY_SECOND = ("test_tune.py", "test_hardening.py", "test_arms.py")


def pytest_collection_modifyitems(session, config, items):
    """Put :data:`HEAVY_FIRST`'s tests at the front, in that order (the rest keep theirs), and with two workers
    :data:`HEAVY_SECOND`'s at the start of the second half."""
    rank = {name: i for i, name in enumerate(HEAVY_FIRST + HEAVY_SECOND)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
    if os.environ.get("PYTEST_XDIST_WORKER_COUNT") == "2":
        second = [it for it in items if it.path.name in HEAVY_SECOND]
        rest = [it for it in items if it.path.name not in HEAVY_SECOND]
        half = len(items) // 2  # worksteal's first share: items[:half]
        items[:] = rest[:half] + second + rest[half:]


@pytest.fixture(scope="session")
def run_dir(tmp_path_factory):
    """A folder shared by every worker of this run (xdist's base temporary folder), for :func:`once`."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def once(run_dir: Path, name: str, build: Callable[[Path], object]) -> Path:
    """Build ``name`` once in this run, whichever worker asks first: ``build(folder)`` fills ``run_dir/name``.

    The others wait on its lock and then use the same folder. A build that failed is not retried: every test
    that needs it fails with the first one's error (kept in ``error.txt``).
    """
    folder = run_dir / name
    folder.mkdir(parents=True, exist_ok=True)
    done, failed = folder / ".done", folder / "error.txt"
    with open(folder / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists() and not failed.exists():
            try:
                build(folder)
            except BaseException as exc:
                failed.write_text(f"{type(exc).__name__}: {exc}")
                raise
            done.write_text(json.dumps({"pid": os.getpid()}))
    if failed.exists():
        pytest.fail(f"building {name} failed in this run: {failed.read_text()[-2000:]}")
    return folder
#: The fast probe design of issue 42 on the clinical premises (poles -5, -8 and -30, -40, eps fixed at 0.06, rho's step
#: after 4 s): its decay and tight LMIs verify on its one-eps path, so its guarantee carries the moving equilibrium's
#: route and the peak route; not certified (the torque leaves the drives' limits).
PROBE = ('premises.kind="derived"', 'premises.conditions="clinical"', "gains.observer_poles=[-30.0, -40.0]",
         "gains.controller_poles=[-5.0, -8.0]", "switching.eps0=0.06", "controller.eps_min=0.06", "check.eps=0.06",
         "premises.step_after=4.0")  # fmt: skip


@pytest.fixture(scope="session")
def probe_certificate(run_dir) -> tuple[Path, dict]:
    """The certificate of :data:`PROBE` (``certify clinical-tuned --set ...``), built once per run: its path and
    its JSON."""

    def build(folder: Path) -> None:
        r = cli_here("certify", "clinical-tuned", *[x for s in PROBE for x in ("--set", s)], "--json",
                     str(folder / "c.json"))  # fmt: skip
        assert r.returncode == 1, r.stdout + r.stderr

    path = once(run_dir, "probe-certificate", build) / "c.json"
    return path, json.loads(path.read_text())


def cli(*args: str) -> subprocess.CompletedProcess:
    """``exo-design args`` as its own process (what a terminal or a CI job sees: the exit code, stdout, stderr)."""
    return subprocess.run([sys.executable, "-m", "exo_design.cli", *map(str, args)], capture_output=True, text=True)


def cli_here(*args: str) -> subprocess.CompletedProcess:
    """``exo-design args`` in this process: the same exit code and output as :func:`cli` without a new interpreter
    (a second or more of imports per call), for the tests that read what a command computes. What only a process
    shows (signals, the libraries' warnings on the terminal, a closed stdout) is the business of the tests that run
    :func:`cli`."""
    import io
    import warnings

    from exo_design.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:  # argparse's usage errors
            code = exc.code if isinstance(exc.code, int) else 2
    return subprocess.CompletedProcess(list(args), code, out.getvalue(), err.getvalue())


SHIPPED_CONSTANTS = REPO / "exo_design" / "data" / "constants.toml"

# The reference states of MODEL_NOTES sections 3 and 5.
Q_TEST = np.array([0.5, 0.4, -0.9, 0.6, -0.7])
QD_TEST = np.array([0.3, -0.2, 0.5, 0.1, -0.4])


@pytest.fixture(scope="session")
def full():
    import exo_design as ex

    return ex.build_model("full")


@pytest.fixture(scope="session")
def paper():
    import exo_design as ex

    return ex.build_model("paper")


@pytest.fixture(scope="session")
def printed():
    import exo_design as ex

    return ex.build_model("printed")


@pytest.fixture
def rng():
    return np.random.default_rng(20130730)


@pytest.fixture
def verify_json(tmp_path):
    """``exo-design verify`` on a certificate given as a JSON document (written to a file of the test's own), in
    this process (:func:`cli_here`)."""

    def run(doc):
        path = tmp_path / "verify.json"
        path.write_text(json.dumps(doc))
        return cli_here("verify", str(path))

    return run


def pin_configuration(model, q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration vector of joint angles q (a continuous joint is (cos q, sin q))."""
    out: list[float] = []
    for joint, qi in zip(model.joints[1:], q, strict=True):
        out += [np.cos(qi), np.sin(qi)] if joint.nq == 2 else [qi]
    return np.array(out)


def random_states(chain, count: int = 50, seed: int = 0):
    """``count`` seeded states (q within the joints' ranges, qd, qdd, tau) of a chain's moving joints."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = np.array([rng.uniform(*b.range) if np.isfinite(b.range).all() else rng.uniform(-np.pi, np.pi)
                      for b in (chain.bodies[i] for i in chain.moving)])  # fmt: skip
        n = chain.n_joints
        yield q, rng.uniform(-2.0, 2.0, n), rng.uniform(-3.0, 3.0, n), rng.uniform(-5.0, 5.0, n)


def akb_frames(q) -> list[np.ndarray]:
    """The frames 1..6 (4 x 4, in frame 0) of the shipped AKB link table at joint angles q (joints 1-5; the locked
    joint 6 at 0), by the modified Denavit-Hartenberg product written here from the table's own rows:
    RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(q_i) TransZ(d_i)."""
    import math
    import tomllib
    from importlib import resources

    rows = tomllib.loads(resources.files("exo_design.data").joinpath("links_akb.toml").read_text())["link"]
    T, out = np.eye(4), []
    for row, qi in zip(rows, [*np.asarray(q, dtype=float), 0.0], strict=True):
        al, th = math.radians(row["alpha_deg"]), qi + math.radians(row.get("theta_deg", 0.0))
        rx = np.array([[1, 0, 0, row["a"]], [0, math.cos(al), -math.sin(al), 0], [0, math.sin(al), math.cos(al), 0],
                       [0, 0, 0, 1]])  # fmt: skip
        rz = np.array([[math.cos(th), -math.sin(th), 0, 0], [math.sin(th), math.cos(th), 0, 0], [0, 0, 1, row["d"]],
                       [0, 0, 0, 1]])  # fmt: skip
        T = T @ rx @ rz
        out.append(T)
    return out
