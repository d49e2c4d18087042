# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# <!-- The executive summary of the design review (exo_design.report.summary): the design, its
# certificate, the requirement checks, the paper's claims and the findings that count, each linked
# to its section. Every number is read from the certificate, the runs' metrics, the requirement
# check or the audit. -->

# %% tags=["parameters"]
design = "paper"
certificate = "reports/certificate.json"
audit = "reports/audit.json"
runs_dir = "reports/runs"
check_dir = "reports/check"
requirements = "clinical"
runs = 100
fast = False

# %%
import exo_design as ex
from exo_design.audit import run_audit
from exo_design.report import compare, laws, review, summary
from exo_design.report.claims import evaluate_claims
from exo_design.requirements import load_requirements

cert = (None if fast else summary.read_json(certificate)) or ex.certify_cached(design).to_dict()
audit_record = (None if fast else summary.read_json(audit)) or run_audit().to_dict()
experiment = review.load_runs(runs_dir, ["paper", "paper-no-adaptation"], design=ex.load_design(design), fast=fast,
                              horizon=5.0 if fast else None)
req = load_requirements(requirements)
check = compare.check_for(req, design, runs=6 if fast else int(runs), seed=req.search.validation_seed,
                          check_dir=check_dir)
law_checks = laws.checks(req, runs=2 if fast else int(runs), seed=req.search.validation_seed, check_dir=check_dir,
                         workers=0 if fast else None)
law_sentence = laws.verdict_sentence(law_checks, laws.nominal_runs(req), *laws.tracking_window(req),
                                     laws.torque_ratings(req))

# %%
summary.show_summary(summary.summary_markdown(
    cert, check=check, claims=evaluate_claims(experiment["paper"], experiment["paper-no-adaptation"]),
    audit=audit_record, adaptive=experiment["paper"], laws=law_sentence))

# %%
summary.show_contents()
