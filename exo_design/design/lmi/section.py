"""The certificate's ``lmi`` section: verified evidence per eps of the switching law, computed or re-checked.

The solves and checks are :mod:`exo_design.design.lmi`'s, the tracking bounds
:mod:`exo_design.design.lmi.bounds`'.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .blocks import STRICTNESS
from .bounds import tracking_bound
from .problem import LmiEvidence, check_evidence, eps_star_lmi, solve_lmi

# --- the certificate's "lmi" section: evidence per eps, computed or re-checked ----------------------------------------

#: At most this many eps of the switching sequence carry evidence (below them Lemma 1's eps* is reached, or the
#: certificate says the sequence was cut).
MAX_SEQUENCE = 64


def _solver_label() -> str:
    from importlib.metadata import PackageNotFoundError, version

    parts = []
    for pkg in ("cvxpy", "clarabel", "scs"):
        try:
            parts.append(f"{pkg} {version(pkg)}")
        except PackageNotFoundError:
            parts.append(f"{pkg} (not installed)")
    return ", ".join(parts)


def switching_sequence(eps0: float, a: float, eps_star: float, floor: float) -> list[tuple[int, float]]:
    """The eps of the switching law (eps_i = eps0 / a^i) that the LMI must cover, as (i, eps_i).

    From the first eps_i below ``eps_star`` (eps*_LMI) down to the first eps_i below ``floor``
    (Lemma 1's eps*, which covers everything below; or the bottom of the scan), at most
    :data:`MAX_SEQUENCE` of them.
    """
    if not (eps_star > 0 and math.isfinite(eps_star)):
        return []
    i0 = 0 if eps0 < eps_star else math.floor(math.log(eps0 / eps_star) / math.log(a)) + 1
    while eps0 / a**i0 >= eps_star:  # the logarithm's rounding
        i0 += 1
    while i0 > 0 and eps0 / a ** (i0 - 1) < eps_star:
        i0 -= 1
    out = []
    for i in range(i0, i0 + MAX_SEQUENCE):
        e = eps0 / a**i
        out.append((i, e))
        if e < floor:
            break
    return out


def _same(a: float, b: float) -> bool:
    """The same eps (written to JSON and recomputed as eps0 / a^i on another machine: to 1e-12)."""
    return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)


def _lookup(evidence: Mapping[float, LmiEvidence], e: float) -> LmiEvidence | None:
    return next((ev for x, ev in evidence.items() if _same(x, e)), None)


def _entry(ev: LmiEvidence, bound: float) -> dict[str, Any]:
    d = ev.to_dict()
    d["tracking_bound"] = bound
    return d


def _parse_entry(x: Any, where: str) -> tuple[float, np.ndarray, list[float], list[float], list[float] | None]:
    from ...errors import ConfigError

    ok = (isinstance(x, Mapping) and {"eps", "P", "multipliers"} <= set(x) and isinstance(x["multipliers"], Sequence)
          and all(isinstance(m, Mapping) and {"t", "lambda"} <= set(m) for m in x["multipliers"]))  # fmt: skip
    if not ok:
        raise ConfigError('expected {"eps", "P": 4 x 4, "multipliers": [{"t", "lambda"}], "margin"}', key=where)
    try:
        eps = float(x["eps"])
        P = np.array(x["P"], dtype=float)
        t = [float(m["t"]) for m in x["multipliers"]]
        lam = [float(m["lambda"]) for m in x["multipliers"]]
        sv = [float(m["s"]) for m in x["multipliers"]] if all("s" in m for m in x["multipliers"]) else None
    except (TypeError, ValueError):
        raise ConfigError("expected numbers in eps, P and the multipliers", key=where) from None
    return eps, P, t, lam, sv


def lmi_section(k: Sequence[float], l: Sequence[float], *, c: float, v: float, rho_min: float, rho_max: float,
                top: float, linear_limit: float | None, eps0: float, a: float, floor: float,
                operating: float | None, linear_stable: bool,
                given: Mapping[str, Any] | None = None,
                gamma: float = 0.0) -> tuple[dict[str, Any], list[str]]:  # fmt: skip
    """The certificate's ``lmi`` section, and (re-checking) what did not verify.

    With ``given`` None the LMI is solved: eps*_LMI by :func:`eps_star_lmi` up to ``top`` (the
    linear limit), then evidence at eps*_LMI, at the operating eps and at every eps of
    :func:`switching_sequence`. With ``given`` (a section read from a certificate) no solver
    runs: every evidence entry is re-checked by :func:`check_evidence` and the section is rebuilt
    from the entries that verify, so a tampered P changes the section (and the verdict); the scan
    and its failures are the record of the solve and are carried over.

    Parameters
    ----------
    k, l : sequence of float
        (k1, k2), (l1, l2) of eq. (3).
    c, v, rho_min, rho_max : float
        Assumption 1 (rate c, bias v) and the interval of rho (fault model).
    gamma : float
        The premise's gamma ||u|| term (derived premises; 0 for assumed ones).
    top, linear_limit : float
        The top of the scan; the linear loop's largest stable eps (None: stable over the whole
        scan of the linear check).
    eps0, a : float
        The switching law (eps_i = eps0 / a^i).
    floor : float
        Below it another proof (Lemma 1) covers the sequence.
    operating : float or None
        The operating eps of ``[check]``.
    linear_stable : bool
        Whether the linear closed loop is stable at the operating eps (a verified LMI there and an
        unstable linear loop would contradict each other: never certified).

    Returns
    -------
    section : dict
    problems : list of str
        With ``given``: the entries that do not verify (else empty).
    """
    problems: list[str] = []
    evidence: dict[float, LmiEvidence] = {}
    if given is None and not (math.isfinite(top) and top > 0):  # the linear loop is unstable at every eps
        e_star, scanned, failures, resolution, solver = 0.0, [], [], None, _solver_label()
    elif given is None:
        scan = eps_star_lmi(k, l, c, rho_min, rho_max, top, gamma=gamma)
        e_star = scan.eps_star
        scanned = [[e, st] for e, st in scan.scanned]
        failures = [{"eps": e, "what": f} for e, f in scan.failures]
        resolution, solver = scan.resolution, _solver_label()
        if scan.evidence is not None:
            evidence[scan.evidence.eps] = scan.evidence
    else:
        from ...errors import ConfigError

        raw = given.get("eps_star")
        if raw is not None and (isinstance(raw, bool) or not isinstance(raw, (int, float))):
            raise ConfigError(f"expected a number or null, found {raw!r}", key="lmi.eps_star")
        e_star = 0.0 if raw is None else float(raw)
        scanned = [list(x) for x in given.get("scan", ())]
        failures = [dict(x) for x in given.get("failures", ())]
        resolution, solver = given.get("resolution"), given.get("solver")
        entries = given.get("evidence", ())
        if not isinstance(entries, Sequence):
            raise ConfigError("expected a list of evidence entries", key="lmi.evidence")
        for i, x in enumerate(entries):
            eps, P, t, lam, sv = _parse_entry(x, f"lmi.evidence[{i}]")
            ok, margin, why = check_evidence(P, t, lam, k=k, l=l, c=c, rho_min=rho_min, rho_max=rho_max, eps=eps,
                                             gamma=gamma, s=sv)  # fmt: skip
            if ok:
                evidence[eps] = LmiEvidence(eps=eps, P=0.5 * (P + P.T), t=tuple(t), lam=tuple(lam), margin=margin,
                                            s=tuple(sv) if sv is not None and gamma > 0 else ())  # fmt: skip
            else:
                problems.append(f"lmi.evidence[{i}] (eps = {eps:.6g}): does not verify: {why}")
        if e_star > 0 and _lookup(evidence, e_star) is None:
            problems.append(f"lmi.eps_star: {e_star:.6g} has no evidence that verifies")
            e_star = 0.0
    wanted = {e_star} if e_star > 0 else set()
    seq = switching_sequence(eps0, a, e_star, floor)
    wanted |= {e for _, e in seq}
    if operating is not None and 0 < operating <= top:
        wanted.add(float(operating))
    for e in sorted(wanted, reverse=True):
        if _lookup(evidence, e) is not None or given is not None:
            continue
        att = solve_lmi(k, l, c, rho_min, rho_max, e, gamma)
        failures.extend({"eps": e, "what": f} for f in att.failures)
        if att.evidence is not None:
            evidence[e] = att.evidence
    found = {e: ev for e in wanted if (ev := _lookup(evidence, e)) is not None}
    entries_out = [_entry(found[e], tracking_bound(found[e], k=k, l=l, c=c, rho_min=rho_min, rho_max=rho_max, v=v,
                                                   gamma=gamma) if v > 0 else 0.0)
                   for e in sorted(found, reverse=True)]  # fmt: skip
    sequence = [{"i": i, "eps": e, "certified": e in found} for i, e in seq]
    # The first switch from which every eps of the sequence (down to the floor) is certified.
    n_sw = None
    for i, e in reversed(seq):
        if e not in found:
            break
        n_sw = i
    reasons: list[str] = []
    n_fail = sum(1 for _, st in scanned if st == "failed")
    if not top > 0:
        reasons.append("the linear closed loop is unstable at every eps: no certificate for the class exists")
    elif e_star > 0:
        reasons.append(f"the LMI (quadratic stability, one P over rho in [{rho_min:g}, {rho_max:g}], every c' <= "
                       f"{c:g}" + (f", gamma = {gamma:.4g}" if gamma > 0 else "")
                       + f") certifies eps = {e_star:.6g} and every eps of its scan below it"
                       + (f", {e_star / linear_limit:.3g} times the linear limit {linear_limit:.4g}"
                          if linear_limit else ""))  # fmt: skip
    else:
        reasons.append("the LMI is not verified at any eps of its scan: nothing is certified by it")
    if operating is not None:
        op_ok = float(operating) in found and linear_stable
        if op_ok:
            reasons.append(f"the LMI's evidence at the operating eps {operating:g} verifies")
        elif float(operating) in found:
            reasons.append(f"the LMI verifies at the operating eps {operating:g} but the linear loop is unstable "
                           "there: a contradiction, not certified")  # fmt: skip
        else:
            reasons.append(f"the LMI has no verified evidence at the operating eps {operating:g}")
        certified = op_ok
    else:
        op_ok = None
        certified = e_star > 0
    if n_sw is not None:
        reasons.append(f"the switching law reaches an eps certified by the LMI after {n_sw} switch(es), and "
                       f"every later eps down to {seq[-1][1]:.4g} is certified by it")  # fmt: skip
    elif seq:
        reasons.append(f"the LMI is not verified at the last eps of the switching sequence it must cover "
                       f"({seq[-1][1]:.4g})")  # fmt: skip
    if failures:
        reasons.append(f"the solvers failed {len(failures)} time(s), at {n_fail} eps of the scan without a retry "
                       "mending it (listed in failures; a failure only withholds a certificate)")  # fmt: skip
    section = {
        "proof": "quadratic stability by the S-procedure (module exo_design.design.lmi), one P over the rho vertices",
        "eps_star": e_star if e_star > 0 else None,
        "resolution": resolution,
        "scan_top": top,
        "linear_limit": linear_limit,
        "strictness": STRICTNESS,
        "solver": solver,
        "scan": scanned,
        "failures": failures,
        "evidence": entries_out,
        "sequence": sequence,
        "switches_to_certified": n_sw,
        "operating_certified": op_ok,
        "verdict": "certified" if certified else "not certified",
        "reasons": reasons,
    }
    return section, problems
