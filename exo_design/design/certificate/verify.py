"""Verify a certificate: its provenance, its consistency, and every number recomputed without a solver."""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ...errors import ConfigError
from ...version import __version__
from ..spec import Design, parse_design, parse_design_text
from .certify import _certify_many
from .fields import _NOT_RECOMPUTED, VERIFY_RTOL, Certificate, _thaw


def _compare(a: Any, b: Any, path: str, out: list[str]) -> None:
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        for k in sorted(set(a) | set(b)):
            if k in _NOT_RECOMPUTED and not path:
                continue
            sub = f"{path}.{k}" if path else k
            if k not in a or k not in b:
                out.append(f"{sub}: present in only one")
            else:
                _compare(a[k], b[k], sub, out)
    elif isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            out.append(f"{path}: {len(a)} items, recomputed {len(b)}")
        else:
            for i, (x, y) in enumerate(zip(a, b, strict=True)):
                _compare(x, y, f"{path}[{i}]", out)
    elif not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (a, b)):
        if a != b:
            out.append(f"{path}: {a!r}, recomputed {b!r}")
    elif not math.isclose(float(a), float(b), rel_tol=VERIFY_RTOL, abs_tol=1e-14):
        out.append(f"{path}: {a!r}, recomputed {b!r}")


def _read_certificate(path: str | Path) -> Certificate:
    from ...config import read_bytes

    source = str(path)
    raw = read_bytes(path, what="certificate JSON file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not UTF-8 text, so not a certificate ({exc.reason})", file=source) from None
    return Certificate.from_json(text, source=source)


def _provenance(cert: Certificate, source: str) -> tuple[Design, list[str]]:
    """The design a certificate rests on, rebuilt from its recorded input, and what does not match."""
    diffs: list[str] = []
    design_doc = cert.data.get("design")
    if not isinstance(design_doc, Mapping):
        raise ConfigError("has no embedded design", file=source, key="design")
    sha = cert.data.get("input_sha256")
    if not isinstance(sha, str):
        raise ConfigError(f"expected a SHA-256 string, found {sha!r}", file=source, key="input_sha256")
    embedded = parse_design(_thaw(design_doc), source=f"{source}: design", sha256=sha)
    inp = cert.data.get("input")
    if inp is None:
        if sha != embedded.canonical_sha256():
            diffs.append("input_sha256: does not match the embedded design (and no input text is recorded)")
        return embedded, diffs
    if not (isinstance(inp, Mapping) and isinstance(inp.get("text"), str) and isinstance(inp.get("overrides"), tuple)
            and all(isinstance(x, str) for x in inp["overrides"])):  # fmt: skip
        raise ConfigError("expected {text: string, overrides: [strings]}", file=source, key="input")
    text = inp["text"]
    if hashlib.sha256(text.encode("utf-8")).hexdigest() != sha:
        diffs.append("input_sha256: is not the SHA-256 of the recorded input text")
    rebuilt = parse_design_text(text, inp["overrides"], source=f"{source}: input")
    if rebuilt.to_dict() != embedded.to_dict():
        diffs.append("design: differs from the design its recorded input (with its overrides) gives")
    return dataclasses.replace(rebuilt, source=str(cert.data.get("source", rebuilt.source)), sha256=sha), diffs


def verify(certificate: Certificate | str | Path) -> list[str]:
    """Check a certificate: its provenance, its consistency, and every number recomputed.

    The design is rebuilt from the recorded input (the file's text and overrides), whose SHA-256
    must be ``input_sha256``; it must equal the embedded design, and ``design_sha256`` its
    canonical hash. Then everything is recomputed from it and compared: numbers to
    :data:`VERIFY_RTOL` relative, strings and booleans exactly. Non-finite numbers are refused on
    reading. Returns the fields that differ (empty: valid; lines starting with "note:" are
    information only).

    Raises
    ------
    ConfigError
        For a file that is not a readable certificate (naming the file and the field).
    """
    if isinstance(certificate, Certificate):
        cert, source = certificate, "certificate"
    else:
        source = str(certificate)
        cert = _read_certificate(certificate)
    design, diffs = _provenance(cert, source)
    given = cert.data.get("lmi")
    if not isinstance(given, Mapping):
        raise ConfigError("has no lmi section (expected the LMI's evidence)", file=source, key="lmi")
    try:
        gg = cert.data.get("guarantee")
        fresh, problems = _certify_many([design], given=[_thaw(given)],
                                        given_guarantee=[_thaw(gg) if isinstance(gg, Mapping) else {}])[0]
    except ConfigError as exc:
        raise ConfigError(exc.detail, file=source, key=exc.key) from None
    diffs += problems
    _compare(cert.to_dict(), fresh.to_dict(), "", diffs)
    diffs += _witnesses(cert, design)
    verdict, eps = cert.data.get("verdict"), cert.data.get("eps_star")
    if verdict == "certified" and not (isinstance(eps, (int, float)) and not isinstance(eps, bool) and eps > 0):
        diffs.append(f"verdict: 'certified' with eps_star {eps!r}, which is not a finite positive number")
    if cert.data.get("exo_design_version") != __version__:
        diffs.append(f"note: written by exo_design {cert.data.get('exo_design_version')}, verified by {__version__}")
    return diffs


def _witnesses(cert: Certificate, design: Design) -> list[str]:
    """Each feasibility witness evaluated by the plant model's own functions, and checked inside the sets (the
    wearers' witnesses inside the plant set's box widened by the wearers' change of the constants)."""
    feas = cert.data.get("feasibility")
    if not isinstance(feas, Mapping) or design.region is None or design.plant_set is None:
        return []
    joints = feas.get("joints")
    if not isinstance(joints, (list, tuple)) or len(joints) != design.joints:
        return [f"feasibility.joints: expected {design.joints} joints' entries"]
    out = _check_entries(joints, design, "feasibility.joints", shift=None)
    if design.plant_set.feasibility_wearers is None:
        return out
    wearers = feas.get("wearers")
    if not isinstance(wearers, Mapping) or not isinstance(wearers.get("joints"), (list, tuple)) or not isinstance(
            wearers.get("constants_shift"), Mapping) or len(wearers["joints"]) != design.joints:  # fmt: skip
        return [*out, f"feasibility.wearers: expected {design.joints} joints' entries and the constants' shift"]
    return out + _check_entries(wearers["joints"], design, "feasibility.wearers.joints",
                                shift=wearers["constants_shift"])  # fmt: skip


def _check_entries(entries: Any, design: Design, where: str, *, shift: Mapping[str, Any] | None) -> list[str]:
    """Each joint's witness of a feasibility section, by :func:`~exo_design.design.premises.feasibility.check_witness`
    inside the region, the plant set's box (widened by ``shift``) and its friction."""
    from dataclasses import asdict

    from ..premises.feasibility import check_witness

    out = []
    ps = design.plant_set
    for i, e in enumerate(entries):
        if not isinstance(e, Mapping) or not isinstance(e.get("witness"), Mapping):
            out.append(f"{where}[{i}].witness: missing (expected the state, plant and torque)")
            continue
        why = check_witness(e["witness"], joint=i, plant=ps.plant, region=asdict(design.region),
                            tolerance=ps.tolerance, shift=shift, friction=ps.friction + ps.interaction)  # fmt: skip
        if why is not None:
            out.append(f"{where}[{i}].witness: {why}")
    return out
