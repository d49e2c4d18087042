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
# The rigid-body model of eq. (1), $M(q)\ddot q + C(q,\dot q)\dot q + G(q) = \tau$, in four
# forms: `links`, derived by the Lagrangian from the Armstrong–Khatib–Burdick link table (the
# ground truth); `full`, the consistent wrist-dependent model in the paper's constants ($C$ from
# the Christoffel symbols of $M$, $G = \partial V/\partial q$); `paper`, the printed model with its
# typos corrected (the paper's own $C$); and `printed`, the paper read literally. Every number
# below is computed by `exo_design` from the shipped data.

# %% tags=["parameters"]
fast = False
grid = 73

# %%
from exo_design.audit import render, run_audit
from exo_design.fmt import fmt
from exo_design.model.forms import FORM_BUILDERS
from exo_design.report import review, review_plots, tables

n_grid = 19 if fast else grid

# %% [markdown]
# ## The forms

# %%
review.show_table("| form | what it is |\n|---|---|\n" + "\n".join(
    f"| {name} | {builder().description} |" for name, builder in FORM_BUILDERS.items())
    + "\n| links | derived from the link table by the Lagrangian (kinetic energy, potential, Christoffel) |\n")

# %% [markdown]
# Tables 1 and 2 of the paper beside the corrected constants of Armstrong, Khatib and Burdick
# (1986), and each form's $M$, $G$ and $C\dot q$ at the reference states, are in the appendix
# ([Reference tables](#reference-tables)).

# %% [markdown]
# ## Positive definiteness over the joint torus

# %%
review.show_table(tables.torus_table(n_grid=n_grid).to_markdown())

# %%
q2, q3, ev, arm = review.min_eigenvalue_grid("paper", n_grid)
review.show(review_plots.fig_min_eigenvalue(q2, q3, ev, arm, "paper"),
            "Smallest eigenvalue of M and of its arm block over the (q2, q3) torus, form 'paper'.")

# %% [markdown]
# ## Energy and skew-symmetry
#
# Unforced and frictionless under gravity, the consistent form conserves $E = T + V$; its
# $\dot M - 2C$ is skew-symmetric (proved in the audit below).

# %%
check = review.energy_check("full", horizon=1.0 if fast else 5.0)
review.show(review_plots.fig_energy(check, "full"),
            f"Energy of the unforced form 'full': relative drift {fmt(check.drift, 'residual')} over {fmt(check.t[-1], digits=6)} s.")

# %% [markdown]
# ## Audit against the derivation from link data
#
# The model derived from the link table is the ground truth; every form is audited against it,
# and the constants are recomputed from the link data by matching trig-monomial coefficients.

# %%
audit = run_audit()
review.show_table(render.properties_table(audit))

# %% [markdown]
# The findings, each with its effect (the largest deviation it causes); what each form has
# against what the derivation gives, and the constants recomputed from the link data, are in the
# appendix.

# %%
review.show_table(render.findings_brief(audit))
