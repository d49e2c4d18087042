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
# # The exoskeleton model
#
# The rigid-body model of eq. (1), $M(q)\ddot q + C(q,\dot q)\dot q + G(q) = \tau$, in three
# forms: `full` (consistent, wrist-dependent; $C$ from the Christoffel symbols of $M$,
# $G = \partial V/\partial q$), `paper` (the printed model with its typos corrected, the paper's
# own $C$) and `printed` (the paper read literally). Every number below is computed by
# `exo_design` from the shipped data.

# %% tags=["parameters"]
fast = False

# %%
from IPython.display import Markdown, display

from exo_design import tables

n_grid = 19 if fast else 73

# %% [markdown]
# ## Constants
#
# Tables 1 and 2 of the paper beside the corrected constants of Armstrong, Khatib and Burdick
# (1986), with the tolerances used for sampling.

# %%
display(Markdown(tables.constants_table().to_markdown()))

# %% [markdown]
# ## The forms at the reference states

# %%
display(Markdown(tables.reference_table().to_markdown()))

# %% [markdown]
# ## Positive definiteness over the joint torus

# %%
display(Markdown(tables.torus_table(n_grid=n_grid).to_markdown()))

# %% [markdown]
# ## Audit against the derivation from link data
#
# The model derived by the Lagrangian from the AKB link table (joint 6 locked) is the ground
# truth. Every form is audited against it; the constants are recomputed from the link data by
# matching trig-monomial coefficients.

# %%
from exo_design.audit import render, run_audit

audit = run_audit()
display(Markdown(render.properties_table(audit)))

# %%
display(Markdown(render.findings_table(audit, limit=40)))

# %%
display(Markdown(render.constants_table(audit)))
