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

# %% tags=["parameters"]
fast = False

# %%
from exo_design.audit import render, run_audit
from exo_design.report import review, summary, tables

summary.show_appendix_start()
audit = run_audit()

# %% [markdown]
# # Reference tables
#
# The long tables the sections refer to; every number here is also in `model_tables.json`,
# or `audit.json`.
#
# ## Constants (Tables 1-2)
#
# Tables 1 and 2 of the paper beside the corrected constants of Armstrong, Khatib and Burdick
# (1986), with the tolerances used for sampling.

# %%
review.show_table(tables.constants_table().to_markdown())

# %% [markdown]
# ## The forms at the reference states

# %%
review.show_table(tables.reference_table().to_markdown())

# %% [markdown]
# ## The audit's findings in full
#
# What each form has against what the derivation gives (expressions shortened; in full in
# `audit.json` and `audit.md`).

# %%
review.show_table(render.findings_table(audit, limit=40))

# %% [markdown]
# ## Constants recomputed from the link data

# %%
review.show_table(render.constants_table(audit))
