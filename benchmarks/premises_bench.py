"""Issues 22 and 23's benchmarks (``benchmarks/run.py --only premises guarantee``): the derived premises cold, again
on a box already derived, and the certificate that uses them cached; the guarantee's own SDP over paper's path."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def timed(fn: Callable[[], object]) -> float:
    """The wall time of one call of ``fn`` (s)."""
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _certify_derived(cache: str) -> float:
    """One new process: ``exo-design certify clinical-tuned`` with premises derived for the clinical conditions (s)."""
    cmd = [sys.executable, "-m", "exo_design.cli", "certify", "clinical-tuned", "--set", 'premises.kind="derived"',
           "--set", 'premises.conditions="clinical"']  # fmt: skip
    t0 = time.perf_counter()
    r = subprocess.run(cmd, env=dict(os.environ, EXO_DESIGN_CACHE=cache), capture_output=True, cwd=REPO)
    if r.returncode not in (0, 1):
        raise RuntimeError(r.stderr.decode()[-400:])
    return time.perf_counter() - t0


@contextlib.contextmanager
def _cache_at(folder: str) -> Iterator[None]:
    """The package's cache in ``folder`` for the block (``$EXO_DESIGN_CACHE``, read at every use)."""
    old = os.environ.get("EXO_DESIGN_CACHE")
    os.environ["EXO_DESIGN_CACHE"] = folder
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("EXO_DESIGN_CACHE", None)
        else:
            os.environ["EXO_DESIGN_CACHE"] = old


def bench_premises(quick: bool) -> list[dict]:
    """Issue 22: the derived premises of the 5-joint arm, cold (target 30 s), and the certificate that uses them once
    they are cached (target 3 s end to end), beside ``exo-design certify paper`` (assumed premises)."""
    from exo_design.design.premises import derive_premises, parse_premises

    _, region, pset = parse_premises({"kind": "derived", "conditions": "clinical"}, source="bench", n=5,
                                     rho=(0.6, 1.2))  # fmt: skip
    derive_premises(region, pset)  # the model forms' compiled caches warm: the derivation itself is timed
    cold = statistics.median(timed(lambda: derive_premises(region, pset)) for _ in range(1 if quick else 3))
    with tempfile.TemporaryDirectory() as cache, _cache_at(cache):
        derive_premises(region, pset, share=True)  # the box's geometry kept
        other = dataclasses.replace(pset, rho_min=0.75, friction=2.0 * pset.friction)
        shared = statistics.median(timed(lambda: derive_premises(region, other, share=True))
                                   for _ in range(1 if quick else 3))  # fmt: skip
    with tempfile.TemporaryDirectory() as cache:
        _certify_derived(cache)  # fills the premises cache (and the compiled models)
        warm = statistics.median(_certify_derived(cache) for _ in range(3 if quick else 5))
    paper = statistics.median(timed(lambda: subprocess.run([sys.executable, "-m", "exo_design.cli", "certify",
                                                             "paper"], capture_output=True, cwd=REPO))
                              for _ in range(3 if quick else 5))  # fmt: skip
    return [
        {"name": "derive the premises, clinical conditions", "unit": "s", "value": cold, "baseline": warm,
         "baseline_name": "certify with them cached, new process", "target": 30.0},
        {"name": "derive again on the box: other rho, friction", "unit": "s", "value": shared,
         "baseline": cold, "baseline_name": "the whole derivation", "target": float("inf")},
        {"name": "certify clinical-tuned, derived premises cached", "unit": "s", "value": warm, "baseline": paper,
         "baseline_name": "exo-design certify paper (assumed)", "target": 3.0},
    ]  # fmt: skip


def bench_guarantee(quick: bool) -> list[dict]:
    """Issue 23: what the guarantee's own SDP (``exo_design.design.lmi.tight``) adds to a certificate: its solves
    over the supervisor's path of ``paper`` (six eps, in this process, the problem built once as in a certificate),
    beside ``exo-design certify paper`` in a new process (target: at most 0.5 s added)."""
    from exo_design.design.certificate import certify
    from exo_design.design.guarantee import supervisor_path
    from exo_design.design.lmi.tight import solve_tight
    from exo_design.design.spec import load_design

    des = load_design("paper")
    cert = certify(des)
    g = cert["gains"]
    path, _ = supervisor_path(des.eps0, des.a, des.eps_min, [x["eps"] for x in cert["lmi"]["sequence"]])
    kw = {"c": des.c, "gamma": 0.0, "v": des.v, "rho_min": des.rho_min, "rho_max": des.rho_max}

    def solves() -> None:
        for e in path:
            solve_tight((g["k1"], g["k2"]), (g["l1"], g["l2"]), eps=e, **kw)

    solves()  # the problem is built once per process, as in a certificate
    sdp = statistics.median(timed(solves) for _ in range(3 if quick else 5))
    paper = statistics.median(timed(lambda: subprocess.run([sys.executable, "-m", "exo_design.cli", "certify",
                                                             "paper"], capture_output=True, cwd=REPO))
                              for _ in range(3 if quick else 5))  # fmt: skip
    return [{"name": f"the guarantee's SDP over paper's path ({len(path)} eps)", "unit": "s", "value": sdp,
             "baseline": paper, "baseline_name": "exo-design certify paper (new process, all of it)",
             "target": 0.5}]  # fmt: skip
