"""exo_design benchmarks: medians, each beside its baseline in the same run.

    python benchmarks/run.py [--out reports/bench.json] [--quick]

Model (issue 2):
* warm start: a new process imports exo_design and builds "full" from the disk cache; beside it
  the cold start of the same process with an empty cache (translation included).
* fdyn of "full": one call from Python, and per state in a batch of 1000; beside it
  ``sympy.lambdify(cse=True)`` of the same M, C, G with ``numpy.linalg.solve``.

Derivation (issue 3):
* "links": a new process derives the shipped 5-DOF arm from its link table with an empty cache
  (derivation, Christoffel symbols, translation) beside the warm start from the cache.
* the audit, end to end in a new process (``exo-design audit``), warm caches.

Certification (issue 4):
* one certificate of the shipped design "paper" (d optimised, rho interval), in-process after
  warm-up, beside the same without optimising d (d fixed at its optimum);
* ``exo-design certify paper`` end to end in a new process, beside ``python -c "import control"``;
* ``certify_many`` of 1000 designs (random poles and bounds), beside a plain loop over ``certify``.

Targets are printed next to the figures; nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def _median_time(fn, *, number: int, repeat: int) -> float:
    """Median over ``repeat`` samples of the mean time of ``number`` calls (s)."""
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - t0) / number)
    return statistics.median(samples)


def _start_time(cache: str, runs: int, form: str = "full") -> float:
    code = f"import exo_design as ex; ex.build_model({form!r})"
    env = dict(os.environ, EXO_DESIGN_CACHE=cache)
    samples = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], env=env, check=True)
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def bench_start(quick: bool) -> list[dict]:
    with tempfile.TemporaryDirectory() as warm_dir:
        _start_time(warm_dir, 1)  # fill the cache
        warm = _start_time(warm_dir, 3 if quick else 7)
    cold_samples = []
    for _ in range(1 if quick else 3):
        with tempfile.TemporaryDirectory() as cold_dir:
            cold_samples.append(_start_time(cold_dir, 1))
    cold = statistics.median(cold_samples)
    return [{"name": "model start, 'full', new process", "unit": "s", "value": warm, "baseline": cold,
             "baseline_name": "cold start (empty cache)", "target": 1.0}]  # fmt: skip


def _lambdify_fdyn(model):
    import sympy as sp

    sym = model.sym
    args = list(sym.q) + list(sym.qd) + list(sym.constants)
    # Flat entry lists: lambdify then returns a tuple, whose constant entries stay scalars.
    mcg = sp.lambdify(args, list(sym.M) + list(sym.C) + list(sym.G), modules="numpy", cse=True)
    p = list(model.params.values)

    def single(q, qd, tau):
        v = np.array(mcg(*q, *qd, *p), dtype=float)
        M, C, G = v[:25].reshape(5, 5), v[25:50].reshape(5, 5), v[50:]
        return np.linalg.solve(M, tau - C @ qd - G)

    def batch(Q, QD, TAU):
        n = Q.shape[0]
        v = mcg(*Q.T, *QD.T, *p)
        flat = np.empty((n, 55))
        for k, e in enumerate(v):
            flat[:, k] = e  # broadcasts the constant entries
        M, C, G = flat[:, :25].reshape(n, 5, 5), flat[:, 25:50].reshape(n, 5, 5), flat[:, 50:]
        rhs = TAU - np.einsum("nij,nj->ni", C, QD) - G
        return np.linalg.solve(M, rhs[..., None])[..., 0]

    return single, batch


def bench_links(quick: bool) -> list[dict]:
    cold = []
    for _ in range(1 if quick else 3):
        with tempfile.TemporaryDirectory() as cold_dir:
            cold.append(_start_time(cold_dir, 1, "links"))
    with tempfile.TemporaryDirectory() as warm_dir:
        _start_time(warm_dir, 1, "links")
        warm = _start_time(warm_dir, 3 if quick else 7, "links")
        env = dict(os.environ, EXO_DESIGN_CACHE=warm_dir)
        audit = []
        for _ in range(1 if quick else 3):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "exo_design.cli", "audit"], env=env, check=True,
                           stdout=subprocess.DEVNULL)  # fmt: skip
            audit.append(time.perf_counter() - t0)
    return [
        {"name": "derive 'links' from link data, new process, cold", "unit": "s", "value": statistics.median(cold),
         "baseline": warm, "baseline_name": "warm start from the cache", "target": 60.0},
        {"name": "'links' warm start, new process", "unit": "s", "value": warm, "baseline": statistics.median(cold),
         "baseline_name": "cold derivation", "target": 1.0},
        {"name": "exo-design audit, end to end", "unit": "s", "value": statistics.median(audit),
         "baseline": statistics.median(cold), "baseline_name": "cold derivation", "target": float("inf")},
    ]  # fmt: skip


def _random_designs(n: int, seed: int) -> list:
    from exo_design.design.spec import load_design, parse_design

    base = load_design("paper").to_dict()
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        doc = json.loads(json.dumps(base))
        doc["gains"]["controller_poles"] = sorted(rng.uniform(-6, -0.5, 2).tolist())
        doc["gains"]["observer_poles"] = sorted(rng.uniform(-20, -3, 2).tolist())
        doc["uncertainty"]["c"] = float(rng.uniform(0, 2))
        lo = float(rng.uniform(0.3, 1.0))
        doc["uncertainty"]["rho_min"], doc["uncertainty"]["rho_max"] = lo, lo + float(rng.uniform(0, 0.8))
        out.append(parse_design(doc, source="bench"))
    return out


def bench_certify(quick: bool) -> list[dict]:
    import exo_design as ex
    from exo_design.design.spec import load_design, parse_design

    des = load_design("paper")
    ex.certify(des)
    fixed = des.to_dict()
    fixed["lyapunov"] = {"d": ex.certify(des)["d"]}
    fixed_design = parse_design(fixed, source="bench")
    reps = 5 if quick else 15
    t_opt = _median_time(lambda: ex.certify(des), number=3, repeat=reps)
    t_fix = _median_time(lambda: ex.certify(fixed_design), number=3, repeat=reps)
    cli, imp = [], []
    for _ in range(2 if quick else 5):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "exo_design.cli", "certify", "paper"], check=True,
                       stdout=subprocess.DEVNULL)  # fmt: skip
        cli.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import control"], check=True)
        imp.append(time.perf_counter() - t0)
    n = 200 if quick else 1000
    designs = _random_designs(n, 3)
    ex.certify_many(designs[:10])
    t0 = time.perf_counter()
    ex.certify_many(designs)
    t_many = time.perf_counter() - t0
    t0 = time.perf_counter()
    for d in designs:
        ex.certify(d)
    t_loop = time.perf_counter() - t0
    return [
        {"name": "certify 'paper', d optimised, in-process", "unit": "ms", "value": t_opt * 1e3,
         "baseline": t_fix * 1e3, "baseline_name": "the same with d fixed at its optimum", "target": 50.0},
        {"name": "exo-design certify paper, end to end", "unit": "s", "value": statistics.median(cli),
         "baseline": statistics.median(imp), "baseline_name": "python -c 'import control' alone", "target": 2.0},
        {"name": f"certify_many, {n} designs, designs per second", "unit": "/s", "value": n / t_many,
         "baseline": n / t_loop, "baseline_name": "a plain loop over certify", "target": float("inf"),
         "higher_is_better": True},
    ]  # fmt: skip


def bench_fdyn(quick: bool) -> list[dict]:
    import exo_design as ex

    model = ex.build_model("full")
    rng = np.random.default_rng(1)
    q, qd, tau = rng.uniform(-1, 1, (3, 5))
    Q, QD, TAU = rng.uniform(-1, 1, (3, 1000, 5))
    single, batch = _lambdify_fdyn(model)
    # Same numbers by both routes (the comparison is of equals).
    np.testing.assert_allclose(single(q, qd, tau), model.fdyn(q, qd, tau), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(batch(Q, QD, TAU), model.fdyn(Q, QD, TAU), rtol=1e-10, atol=1e-12)
    reps = 5 if quick else 15
    t_single = _median_time(lambda: model.fdyn(q, qd, tau), number=2000, repeat=reps)
    t_single_ref = _median_time(lambda: single(q, qd, tau), number=200, repeat=reps)
    t_batch = _median_time(lambda: model.fdyn(Q, QD, TAU), number=20, repeat=reps) / 1000
    t_batch_ref = _median_time(lambda: batch(Q, QD, TAU), number=5, repeat=reps) / 1000
    return [
        {"name": "fdyn 'full', one call from Python", "unit": "us", "value": t_single * 1e6,
         "baseline": t_single_ref * 1e6, "baseline_name": "sympy.lambdify(cse=True) + numpy.linalg.solve",
         "target": 30.0},
        {"name": "fdyn 'full', per state in a batch of 1000", "unit": "us", "value": t_batch * 1e6,
         "baseline": t_batch_ref * 1e6, "baseline_name": "sympy.lambdify(cse=True), vectorised + batched solve",
         "target": 5.0},
    ]  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(REPO / "reports" / "bench.json"))
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    args = ap.parse_args()
    rows = bench_start(args.quick) + bench_fdyn(args.quick) + bench_links(args.quick) + bench_certify(args.quick)
    print(f"{'benchmark':50s} {'median':>10s} {'baseline':>10s} {'ratio':>7s} {'target':>8s}  baseline")
    for r in rows:
        higher = r.pop("higher_is_better", False)
        r["ratio"] = r["value"] / r["baseline"] if higher else r["baseline"] / r["value"]  # > 1: better than baseline
        r["meets_target"] = r["value"] >= r["target"] if higher else r["value"] <= r["target"]
        target = "-" if r["target"] == float("inf") else "<=" + format(r["target"], "g") + r["unit"]
        print(f"{r['name']:50s} {r['value']:9.3g}{r['unit']:>1s} {r['baseline']:9.3g}{r['unit']:>1s} "
              f"{r['ratio']:6.1f}x {target:>8s}  {r['baseline_name']}")  # fmt: skip
        if r["target"] == float("inf"):
            r["target"] = None
    meta = {"python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
            "date": time.strftime("%Y-%m-%dT%H:%M:%S")}  # fmt: skip
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps({"meta": meta, "results": rows}, indent=2) + "\n")
    tmp.replace(out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
