"""Parameter sets: shipped values against MODEL_NOTES section 2, immutability, sampling, bad files."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from conftest import SHIPPED_CONSTANTS

import exo_design as ex
from exo_design import ConfigError

# MODEL_NOTES section 2: (corrected value, tolerance) of every constant the paper gets wrong,
# and what the paper prints for them.
CORRECTED = {
    "I11": (0.00124, 0.0003), "I12": (-0.000058, 0.000015), "I13": (0.69, 0.02), "I14": (-0.134, 0.014),
    "I15": (0.0238, 0.012), "I16": (-0.00379, 0.0009), "I17": (0.000431, 0.00013), "Im3": (0.827, 0.093),
    "I25": (0.0003, 0.0014), "I26": (-0.000202, 0.0008), "g2": (-8.44, 0.20), "g5": (-0.0282, 0.0056),
}  # fmt: skip
PRINTED = {"I11": -0.0124, "I12": 0.000058, "I13": -0.69, "I14": 0.134, "I15": 0.238, "I16": 0.00379,
           "I17": 0.000642, "g2": -8.43, "g5": -0.0292}  # fmt: skip


def test_shipped_corrected_values_match_the_notes():
    p = ex.load_parameters()
    assert len(p) == 32 and p.which == "corrected"
    # Exact comparisons in this file: numbers read from a TOML file are the decimal literals themselves.
    for name, (value, tol) in CORRECTED.items():
        assert p[name] == value and p.tolerance[name] == tol, name
    # Untouched constants keep the printed value.
    assert p["I1"] == 1.14 and p["I19"] == 1.75 and p["I20"] == 0.333 and p["g1"] == -37.2


def test_printed_set_holds_the_paper_values_and_says_what_it_lacks():
    p = ex.load_parameters(which="printed")
    for name, value in PRINTED.items():
        assert p[name] == value, name
    unprinted = {n for n in p.names if p.info[n].printed is None}
    assert unprinted == {"Im3", "I25", "I26"}
    assert all(any(n in note for note in p.notes) for n in unprinted)
    assert p["Im3"] == 0.827  # falls back to the corrected value


def test_every_constant_has_provenance():
    p = ex.load_parameters()
    for name in p.names:
        c = p.info[name]
        assert c.unit in ("kg m^2", "N m") and c.akb, name
        if c.printed is not None and c.printed != c.value:
            assert c.note, f"{name} is corrected but has no note"


def test_parameter_set_is_immutable():
    p = ex.load_parameters()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.values = ()  # type: ignore[misc]
    with pytest.raises(TypeError):
        p.nominal["I1"] = 0.0  # type: ignore[index]
    v = p.vector()
    v[0] = 99.0
    assert p["I1"] == 1.14


def test_sample_is_uniform_within_tolerance_and_seeded():
    p = ex.load_parameters()
    a, b = p.sample(7), p.sample(np.random.default_rng(7))
    assert a == b  # exact: the same seed draws the same numbers
    draws = np.array([p.sample(np.random.default_rng(s)).values for s in range(3000)])
    nom, tol = np.array(p.values), np.array(p.tolerances)
    assert np.all(np.abs(draws - nom) <= tol * (1 + 1e-12))
    # Closed form of the uniform law on [nom - tol, nom + tol]: mean nom, variance tol^2 / 3.
    n = draws.shape[0]
    sd_mean = tol / math.sqrt(3 * n)
    assert np.all(np.abs(draws.mean(axis=0) - nom) <= 4.5 * sd_mean + 1e-15)
    np.testing.assert_allclose(draws.var(axis=0), tol**2 / 3, rtol=0.1)
    assert a.tolerances == p.tolerances


def test_replace_changes_only_the_given_values():
    p = ex.load_parameters()
    q = p.replace(I13=0.7, g1=-37.0)
    assert q["I13"] == 0.7 and q["g1"] == -37.0
    assert [n for n in p.names if p[n] != q[n]] == ["I13", "g1"]
    assert p["I13"] == 0.69
    with pytest.raises(ConfigError, match="I99"):
        p.replace(I99=1.0)
    with pytest.raises(ConfigError, match="I13"):
        p.replace(I13=float("nan"))
    with pytest.raises(ConfigError, match="I13"):
        p.replace(I13="0.7")  # type: ignore[arg-type]


def test_unknown_which_is_rejected():
    with pytest.raises(ConfigError, match="corrected, printed"):
        ex.load_parameters(which="nominal")  # type: ignore[arg-type]


def test_a_copy_of_the_shipped_file_loads_identically(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text(SHIPPED_CONSTANTS.read_text())
    a, b = ex.load_parameters(f), ex.load_parameters()
    assert a.values == b.values and a.tolerances == b.tolerances and a.source == str(f)


def _edit(text: str, name: str, old: str, new: str) -> str:
    """Replace ``old`` by ``new`` inside the [constants.NAME] table."""
    start = text.index(f"[constants.{name}]\n")
    end = text.find("\n[", start + 1)
    end = len(text) if end < 0 else end
    lines = text[start:end].split("\n")
    hits = [i for i, line in enumerate(lines) if line.startswith(old.rstrip("\n"))]
    assert len(hits) == 1, (name, old)
    lines[hits[0]] = (new + lines[hits[0]][len(old.rstrip("\n")):]).rstrip("\n") if new else None
    return text[:start] + "\n".join(x for x in lines if x is not None) + text[end:]


def _drop(text: str, name: str) -> str:
    start = text.index(f"[constants.{name}]\n")
    end = text.find("\n[", start + 1)
    return text[:start] + text[end + 1 :]


BAD_FILES = {
    "missing constant": (lambda t: _drop(t, "I7"), "constants.I7"),
    "missing value": (lambda t: _edit(t, "I8", "value = 0.372\n", ""), "constants.I8.value"),
    "missing tolerance": (lambda t: _edit(t, "I8", "tolerance = 0.031\n", ""), "constants.I8.tolerance"),
    "unknown constant": (lambda t: t + "\n[constants.I99]\nvalue = 1.0\ntolerance = 0.1\n", "constants.I99"),
    "unknown field": (lambda t: _edit(t, "g3", "unit =", "colour = 1\nunit ="), "constants.g3.colour"),
    "unknown top-level key": (lambda t: "extra = 1\n" + t, "extra"),
    "non-numeric value": (lambda t: _edit(t, "I5", "value = -0.0213", 'value = "-0.0213"'), "constants.I5.value"),
    "boolean value": (lambda t: _edit(t, "I5", "value = -0.0213", "value = true"), "constants.I5.value"),
    "nan value": (lambda t: _edit(t, "I9", "value = -0.011", "value = nan"), "constants.I9.value"),
    "infinite value": (lambda t: _edit(t, "I9", "value = -0.011", "value = -inf"), "constants.I9.value"),
    "infinite tolerance": (lambda t: _edit(t, "g4", "tolerance = 0.025", "tolerance = inf"), "constants.g4.tolerance"),
    "negative tolerance": (lambda t: _edit(t, "g1", "tolerance = 0.5", "tolerance = -0.5"), "constants.g1.tolerance"),
    "negative printed tolerance": (
        lambda t: _edit(t, "g1", "printed_tolerance = 0.5", "printed_tolerance = -0.5"),
        "constants.g1.printed_tolerance",
    ),
    "non-numeric printed": (lambda t: _edit(t, "I2", "printed = 1.43", "printed = [1.43]"), "constants.I2.printed"),
    "constant not a table": (lambda t: _drop(t, "I3") + "\n[constants]\nI3 = 1.38\n", "constants.I3"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_parameter_file_names_file_and_key(tmp_path, case):
    mutate, key = BAD_FILES[case]
    f = tmp_path / "bad.toml"
    f.write_text(mutate(SHIPPED_CONSTANTS.read_text()))
    with pytest.raises(ConfigError) as info:
        ex.load_parameters(f)
    msg = str(info.value)
    assert str(f) in msg and key in msg, msg
    assert info.value.file == str(f) and info.value.key == key


def test_malformed_and_missing_files(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("[constants.I1\nvalue = 1\n")
    with pytest.raises(ConfigError, match=re.escape(str(f)) + ".*malformed TOML"):
        ex.load_parameters(f)
    with pytest.raises(ConfigError, match="no such file"):
        ex.load_parameters(tmp_path / "absent.toml")
    with pytest.raises(ConfigError, match="directory"):
        ex.load_parameters(tmp_path)
    g = tmp_path / "binary.toml"
    g.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match="UTF-8"):
        ex.load_parameters(g)
