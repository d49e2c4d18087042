"""The report side (issue 14): one number formatter, fitted tables, the summary's numbers against their
sources, a design beside its baseline, and the explorer driven through its widgets."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from exo_design.design.certificate import certify_cached
from exo_design.fmt import fmt, fmt_percent
from exo_design.report import typeset

# -- fmt -------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("x", "kind", "text"), [
    (0.000432288, "default", "4.323e-4"), (0.000432288, "constant", "4.32288e-4"), (0.5000000000000001, "eps", "0.5"),
    (0.029966505858311704, "eps", "0.02997"), (153.83094486388688, "ratio", "154"), (-6.000000000000002, "ratio", "-6"),
    (2.152293714699629e-14, "residual", "2.2e-14"), (1e308, "default", "1e308"), (1e-300, "default", "1e-300"),
    (99999.5, "default", "1e5"), (0.00099996, "default", "0.001"), (-0.0, "default", "0"), (0.0, "eps", "0"),
    (float("nan"), "default", "NaN"), (float("inf"), "default", "∞"), (None, "default", "–"), (True, "default", "yes"),
    (12345678, "default", "12345678"),
])  # fmt: skip
def test_fmt_gives_each_kind_its_digits(x, kind, text):
    assert fmt(x, kind) == text


def test_fmt_refuses_an_unknown_kind_and_appends_units():
    with pytest.raises(ValueError, match="unknown kind"):
        fmt(1.0, "speed")
    assert fmt(4.05, "torque", unit="N m") == "4.05 N m"
    assert fmt_percent(0.95) == "95 %" and fmt_percent(None) == "–"


@given(st.floats(min_value=-1e300, max_value=1e300, allow_nan=False).filter(lambda v: v == 0 or abs(v) > 1e-300),
       st.integers(min_value=1, max_value=8))  # fmt: skip
def test_fmt_rounds_to_its_significant_digits(x, d):
    # The text read back is x rounded to d significant digits: within half a unit of the last digit shown.
    text = fmt(x, digits=d)
    assert re.fullmatch(r"-?\d+(\.\d+)?(e-?\d+)?", text), text
    y = float(text)
    assert abs(y - x) <= 0.5 * 10.0 ** (math.floor(math.log10(abs(x))) - d + 1) * (1 + 1e-9) if x else y == 0
    mantissa = re.sub(r"e.*", "", text).lstrip("-")
    digits = mantissa.replace(".", "").lstrip("0") if "." in mantissa else mantissa.lstrip("0").rstrip("0")
    assert len(digits) <= d, text  # no more digits shown than asked (an integer's trailing zeros are not digits)


# -- typeset ---------------------------------------------------------------------------------------------------------


def test_markdown_tables_are_found_and_math_keeps_its_bars():
    md = "**A title**\n\n| what | value |\n|---|---|\n| $\\|x_1\\|$ (rad) | 0.01 |\n| a \\| b | 2 |\n\nafter"
    blocks = typeset.parse_blocks(md)
    assert blocks[0] == "**A title**" and blocks[2] == "after"
    table = blocks[1]
    assert table.header == ("what", "value")
    assert table.rows == (("$\\|x_1\\|$ (rad)", "0.01"), ("a \\| b", "2"))
    assert typeset.table_numbers(md) == ["0.01", "2"]


@pytest.mark.parametrize(("cell", "tex"), [
    ("a_b & 50 %", r"a\_b \& 50 \%"), ("`x_1`", r"\texttt{x\_1}"), ("**bold**", r"\textbf{bold}"),
    ("[the audit](#audit-against)", r"\hyperref[audit-against]{the audit}"), ("a \\| b", "a | b"),
    ("$\\varepsilon^*$ of $T$", "$\\varepsilon^*$ of $T$"), ("2 \\* 3", "2 * 3"),
])  # fmt: skip
def test_cells_become_latex(cell, tex):
    assert typeset.latex_inline(cell) == tex


def test_a_table_that_fits_keeps_natural_columns_and_a_wide_one_wraps_its_text():
    narrow = typeset.MarkdownTable(("name", "value (s)"), (("settle", "0.83"), ("fault", "4")))
    tex = typeset.latex_table(narrow)
    assert r"\begin{longtable}{lr}" in tex and "xltabular" not in tex
    wide = typeset.MarkdownTable(("id", "what the form has", "what the derivation gives", "effect"),
                                 tuple((f"F{i}", "a long expression " * 4, "another long one " * 4, "0.1")
                                       for i in range(3)))  # fmt: skip
    tex = typeset.latex_table(wide)
    assert r"\begin{xltabular}{\linewidth}" in tex and tex.count("X") >= 2 and "footnotesize" in tex
    # the X columns' widths average to one (tabularx's rule for \hsize weights)
    weights = [float(w) for w in re.findall(r"\\hsize=([0-9.]+)\\hsize", tex)]
    assert len(weights) == 2 and abs(sum(weights) / len(weights) - 1.0) < 1e-3


def test_a_long_expression_may_break_after_its_operators():
    tex = typeset.latex_inline("I10*(4*cos(q2)^2-1)+I11*sin(q3)")
    assert tex.count(r"\allowbreak{}") >= 5 and tex.replace(r"\allowbreak{}", "") == r"I10*(4*cos(q2)\textasciicircum{}2-1)+I11*sin(q3)"


# -- the summary: every number from a source ---------------------------------------------------------------------


def _leaves(x, out):
    if isinstance(x, dict):
        for v in x.values():
            _leaves(v, out)
    elif isinstance(x, (list, tuple)):
        for v in x:
            _leaves(v, out)
    elif isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x):
        out.append(float(x))
    elif isinstance(x, str):  # a number quoted in a text of the source (a design's rationale)
        out += [float(m) for m in re.findall(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", x)]
    return out


def _shown_numbers(markdown):
    """(value, significant digits, is a percentage) of every number a reader sees in the summary text."""
    text = re.sub(r"\]\(#[^)]*\)", "]", markdown)  # link targets
    text = re.sub(r"`[^`]*`", " ", text)  # names, ids, hashes
    text = re.sub(r"\$[^$]*\$", " ", text)  # symbols
    out = []
    for m in re.finditer(r"(?<![\w.])-?\d+(\.\d+)?(e-?\d+)?(?![\w.])( ?%)?", text):
        tok = m.group(0).replace("%", "").strip()
        mant = re.sub(r"e.*", "", tok).replace("-", "").replace(".", "").lstrip("0")
        out.append((float(tok), max(1, len(mant)), "%" in m.group(0)))
    return out


def test_every_number_of_the_summary_is_in_the_certificate_the_metrics_the_check_or_the_audit():
    import exo_design as ex
    from exo_design.audit import run_audit
    from exo_design.check import check_design
    from exo_design.report import review, summary
    from exo_design.report.claims import evaluate_claims
    from exo_design.requirements import load_requirements

    cert = certify_cached("paper").to_dict()
    audit = run_audit().to_dict()
    runs = review.load_runs(None, ["paper", "paper-no-adaptation"], fast=True, horizon=5.0)
    req = load_requirements("clinical")
    check = check_design(req, ex.load_design("paper"), runs=2, seed=99, workers=0)
    md = summary.summary_markdown(cert, check=check, audit=audit, adaptive=runs["paper"],
                                  claims=evaluate_claims(runs["paper"], runs["paper-no-adaptation"]))  # fmt: skip
    sources = np.array(_leaves([cert, check.to_dict(), audit, dict(runs["paper"].metrics)], []))
    shown = _shown_numbers(md)
    assert len(shown) >= 25, shown
    for x, sig, percent in shown:
        target = x / 100.0 if percent else x
        scale = 10.0 ** (math.floor(math.log10(abs(x))) - sig + 1) if x else 1e-12
        tol = 0.5 * scale * (1e-2 if percent else 1.0) * (1 + 1e-9)
        assert np.any(np.abs(sources - target) <= tol), f"{x} (shown with {sig} digits) is in no source"
    # and the headline numbers are there, formatted by the one helper
    for v in (cert["eps_star"], cert["lmi"]["eps_star"], cert["sampled"]["eps_min"]):
        assert fmt(v, "eps") in md


# -- a design beside its baseline ------------------------------------------------------------------------------


def test_the_pair_compared_and_its_labels():
    from exo_design.report import compare

    same = compare.compared_pair("paper", "paper")
    assert (same.reviewed, same.baseline) == ("clinical-tuned", "paper") and "itself" in same.note
    other = compare.compared_pair("clinical-tuned", "paper")
    assert (other.reviewed, other.baseline) == ("clinical-tuned", "paper")
    assert compare.labels(compare.Pair("a/paper.toml", "paper", "")) == ("paper", "paper (baseline)")


def test_the_certificates_side_by_side_show_each_designs_numbers():
    from exo_design.report import compare

    a, b = (certify_cached(name).to_dict() for name in ("clinical-tuned", "paper"))
    md = compare.certificate_side_by_side({"tuned": a, "paper": b})
    row = next(r for r in md.splitlines() if r.startswith("| ε* by the LMI"))
    assert row == f"| ε* by the LMI | {fmt(a['lmi']['eps_star'], 'eps')} | {fmt(b['lmi']['eps_star'], 'eps')} |"
    assert "poles -2, -3" in md and "| verdict | certified | certified |" in md


def test_a_check_is_read_back_only_when_it_is_this_check(tmp_path):
    import exo_design as ex
    from exo_design.check import CheckResult, check_design
    from exo_design.errors import ConfigError
    from exo_design.report import compare
    from exo_design.requirements import load_requirements

    req = load_requirements("clinical")
    res = check_design(req, ex.load_design("paper"), runs=1, seed=99, workers=0)
    back = CheckResult.from_dict(json.loads(json.dumps(res.to_dict())))
    assert back == res and res.design_sha256 == ex.load_design("paper").canonical_sha256()
    path = tmp_path / "paper.json"
    path.write_text(json.dumps(res.to_dict()))
    assert compare.check_for(req, "paper", runs=1, seed=99, check_dir=tmp_path, workers=0) == res
    stale = dict(res.to_dict(), design_sha256="0" * 64, fraction=0.123)  # another design's content
    path.write_text(json.dumps(stale))
    again = compare.check_for(req, "paper", runs=1, seed=99, check_dir=tmp_path, workers=0)
    assert again.fraction == res.fraction and again.fraction != 0.123
    with pytest.raises(ConfigError, match="exo-design check --json"):
        CheckResult.from_dict({"exo_design_check": 1, "design": "x"}, source="bad.json")


# -- the explorer, driven through its widgets --------------------------------------------------------------------


@pytest.fixture(scope="module")
def explorer():
    pytest.importorskip("ipywidgets")
    from exo_design.report.explorer import Explorer

    e = Explorer("paper", "paper")
    yield e
    e.close()


def _certificate_of(e):
    import exo_design as ex

    return ex.certify(e.design())


def test_the_explorer_shows_the_certificate_of_its_sliders(explorer):
    e = explorer
    e.sliders["controller_pole_1"].value = -2.5
    cert = _certificate_of(e)
    shown = e.last.certificate
    assert shown["design_sha256"] == cert["design_sha256"]
    for key in ("eps_star", "sigma"):
        assert shown[key] == pytest.approx(cert[key], rel=1e-12)
    assert shown["lmi"]["eps_star"] == pytest.approx(cert["lmi"]["eps_star"], rel=1e-12)
    assert shown["sampled"]["eps_min"] == pytest.approx(cert["sampled"]["eps_min"], rel=1e-12)
    assert fmt(cert["eps_star"], "eps") in e.numbers.value and fmt(cert["lmi"]["eps_star"], "eps") in e.numbers.value
    assert "<svg" in e.window.value and "<polyline" in e.figure.value


def test_the_outputs_move_as_the_certificate_functions_say(explorer):
    import exo_design as ex

    e = explorer
    e.sliders["c"].value = 0.5
    low = e.last.certificate
    e.sliders["c"].value = 1.0
    high = e.last.certificate
    # Lemma 1's eps* falls as the uncertainty rate grows, and the explorer shows what certify gives
    assert high["eps_star"] < low["eps_star"]
    assert high["eps_star"] == pytest.approx(_certificate_of(e)["eps_star"], rel=1e-12)
    e.sliders["c"].value = 0.5
    # half the sample rate, twice the sampled loop's eps_min (eps_min scales with h; tested to 2e-3 in test_sampled)
    e.sliders["sample_rate"].value = 1000.0
    at_1k = e.last.certificate["sampled"]["eps_min"]
    before = e.window.value
    e.sliders["sample_rate"].value = 500.0
    at_500 = e.last.certificate["sampled"]["eps_min"]
    assert at_500 / at_1k == pytest.approx(2.0, rel=2e-2)
    assert at_500 == pytest.approx(ex.certify(e.design())["sampled"]["eps_min"], rel=1e-12)
    assert e.window.value != before
    e.sliders["sample_rate"].value = 1000.0


def test_the_explorers_run_is_the_run_simulate_gives(explorer):
    import exo_design as ex

    e = explorer
    e.sliders["eps0"].value = 0.3
    run = e.last.run
    ref = ex.simulate(design=e.design(), scenario=e.scenario(), compile_c=False)
    assert np.allclose(run.x1, ref.x1, rtol=0, atol=1e-12) and np.array_equal(run.eps, ref.eps)
    for key in ("max_x1", "final_eps", "n_switches", "final_eps_certified_by", "eps_star"):
        assert run.metrics[key] == ref.metrics[key], key
    assert (run.certified_by, run.lmi_eps, run.eps_min_sampled) == (ref.certified_by, ref.lmi_eps,
                                                                     ref.eps_min_sampled)  # fmt: skip
    assert all(t > 0 for t in e.timings)


def test_the_explorer_runs_a_baseline_law_with_its_own_sliders():
    """A baseline's design gets a factor slider per parameter of its law (every joint scaled together) and the sample
    rate; an update shows what certify_law and simulate give for the design the sliders describe."""
    pytest.importorskip("ipywidgets")
    import exo_design as ex
    from exo_design.design.law_certificate import certify_law
    from exo_design.report.explorer import Explorer

    e = Explorer("clinical-smc", "clinical", horizon=6.0)  # past the fault at 5 s
    try:
        assert set(e.sliders) == {"law.lam", "law.k", "law.phi", "sample_rate"}
        base = ex.load_design("clinical-smc").law
        e.sliders["law.k"].value = 2.0
        d = e.design()
        np.testing.assert_allclose(d.law.k, 2.0 * np.asarray(base.k), rtol=1e-15)
        assert d.law.lam == base.lam and d.law.phi == base.phi
        shown = e.last.certificate
        assert shown["claims"] == certify_law(d).to_dict()["claims"]
        assert f"tracking</td><td style='text-align:right'>{shown['claims']['tracking']['verdict']}" in \
            e.numbers.value
        assert "What theory gives law sliding-mode" in e.window.value and "<polyline" in e.figure.value
        ref = ex.simulate(design=d, scenario=e.scenario(), compile_c=False)
        np.testing.assert_allclose(e.last.run.x1, ref.x1, rtol=0, atol=1e-12)
        assert fmt(ref.metrics["max_x1"], "angle") in e.numbers.value
    finally:
        e.close()


def test_a_trajectory_certificate_is_never_a_verdict():
    import exo_design as ex
    from exo_design.design.certificate import trajectory_certificate

    d = ex.load_design("paper")
    quick, full = trajectory_certificate(d), ex.certify(d)
    assert quick["verdict"] == "not computed" and full["verdict"] == "certified"
    assert quick["lmi"]["verdict"] == "not computed" and len(quick["lmi"]["evidence"]) == 0
    lemma = ex.load_design("paper", ["check.by=\"lemma1\""])  # another deciding proof: still no verdict
    assert trajectory_certificate(lemma)["verdict"] == "not computed"
    for key in ("gains", "sigma", "switching"):
        assert quick[key] == full[key], key


def test_jupyterlab_serves_the_explorer_with_its_widgets():
    # What `make explore` starts, headless: JupyterLab on the project, the explorer notebook readable as a
    # notebook, and the widgets' extension enabled (without it the sliders would not render).
    import socket
    import subprocess
    import sys
    import time
    import urllib.request
    from pathlib import Path

    from conftest import REPO

    jupyter = Path(sys.executable).parent / "jupyter"
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([str(jupyter), "lab", "--no-browser", f"--port={port}", "--ServerApp.ip=127.0.0.1",
                             "--IdentityProvider.token=exo", f"--notebook-dir={REPO}", "--allow-root"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip

    def get(path):
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}?token=exo", timeout=10) as r:
            return json.loads(r.read())

    try:
        deadline = time.monotonic() + 90
        while True:
            try:
                nb = get("/api/contents/notebooks/explore.py")
                break
            except OSError:
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise
                time.sleep(0.5)
        assert nb["type"] in ("notebook", "file") and "Explorer" in json.dumps(nb["content"])
        extensions = {e["name"]: e for e in get("/lab/api/extensions")}
        widgets = extensions.get("jupyter-widgets-jupyterlab-manager")
        assert widgets is not None, sorted(extensions)
        assert widgets.get("enabled", True) and widgets.get("status", "ok") in ("ok", None), widgets
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_the_dead_zone_finding_names_the_dead_zone_the_run_used():
    # A design with its own [controller] dead_zone runs with it, so the finding must say so (not the paper's 2 M varsigma).
    import exo_design as ex
    from exo_design.report import review, summary

    tuned = ex.load_design("clinical-tuned").dead_zone  # the shipped tune's own (0.00447 rad since issue 41)
    for name, phrase in (("clinical-tuned", f"the design's dead zone ({tuned:.3g} rad)"),
                         ("paper", "the paper's dead zone (constant 2Mς = 4.26)")):  # fmt: skip
        cert = certify_cached(name).to_dict()
        run = review.load_runs(None, ["paper"], design=ex.load_design(name), fast=True, horizon=5.0)["paper"]
        md = summary.summary_markdown(cert, adaptive=run)
        assert phrase in md, md[-600:]
