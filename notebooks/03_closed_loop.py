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
# # The paper's experiment
#
# Section 4 of the paper: $q_{di} = \sin(t + i\pi/5)$, $q(0) = (0, 4, 5.5, 5.5, 5)$,
# $\varepsilon(0) = 0.5$, and at $t = 4$ s a friction torque of 0.5 N m and an actuator
# effectiveness $\rho = 1.2$; 20 s, with the adaptive switching mechanism and without it. The plant
# is the consistent model `full`, the controller uses the corrected printed model `paper`.

# %% tags=["parameters"]
design = "paper"
runs_dir = "reports/runs"
scenarios = "paper paper-no-adaptation nominal clinical"
fast = False

# %%
import exo_design as ex
from exo_design.report import plotting, review, review_plots
from exo_design.report.claims import claims_table, evaluate_claims

runs = review.load_runs(runs_dir, ["paper", "paper-no-adaptation"], design=ex.load_design(design), fast=fast,
                        horizon=5.0 if fast else None)
adaptive, fixed = runs["paper"], runs["paper-no-adaptation"]
others = review.load_runs(runs_dir, scenarios.split(), design=ex.load_design(design), fast=fast,
                          horizon=5.0 if fast else None)

# %% [markdown]
# ## Position tracking (Figs. 3-7)

# %%
review.show(review_plots.fig_tracking_all(adaptive), "Figs. 3-7: each joint (blue) against its reference (grey).")

# %% [markdown]
# ## Rate errors and their estimates (Figs. 8-12)

# %%
for j in (1, 2):
    review.show(plotting.fig_rate_estimate(adaptive, j),
                f"Fig. {7 + j}: the rate error of joint {j} and the observer's estimate.")

# %% [markdown]
# ## The switching mechanism (Figs. 13-14) and the input (Fig. 15)

# %%
review.show(plotting.fig_switching(adaptive), "Fig. 13: the threshold T(t) and the switching variable θ(t).")
review.show(plotting.fig_gain(adaptive), "Fig. 14: the gain ε(t) with the certified ε*.")
review.show(plotting.fig_torque(adaptive), "Fig. 15: the input torques.")

# %% [markdown]
# ## Without adaptation (Fig. 16)

# %%
review.show(plotting.fig_joint1_error(fixed), "Fig. 16: q₁ − q_d1 with ε fixed at 0.5.")
review.show(review_plots.fig_supervisors({"adaptive": adaptive, "eps fixed": fixed}),
            "The tracking error with and without the adaptive mechanism.")

# %% [markdown]
# ## The paper's claims against the measurements

# %%
review.show_table(claims_table(evaluate_claims(adaptive, fixed)))

# %%
review.show_table(review.metrics_table({"adaptive": adaptive, "eps fixed": fixed}))

# %% [markdown]
# ## Assumption 1 measured: what the certificates rest on
#
# Every run records $\delta(t) = \dot x_2 - \rho u$ from the plant's dynamics and the bound of its
# certificate's premises. The paper's design *assumes* $\|\delta\| \le c(\|x_1\| + \|x_2\|) + v$ with
# $c = v = 0.5$; the clinical run below uses `clinical-tuned` with premises *derived* for the clinical
# conditions (every plant of the Table 1-2 box, $\rho \in [0.6, 1.2]$), $\|\delta\| \le c(\|x_1\| + \|x_2\|) + v + \gamma\|u\|$.

# %%
from exo_design.report import premises as prem

measured = {"paper (design paper, assumed)": adaptive, "clinical (clinical-tuned, derived)": prem.derived_clinical_run(fast=fast)}
review.show(prem.fig_premises(measured), "‖δ‖ measured against the premise's bound: the paper's run violates its "
            "assumed premises at the start (peaking) and after the fault; the clinical run stays within its derived "
            "bound.")
review.show_table(prem.premises_table(measured))

# %% [markdown]
# ## Every scenario of this report

# %%
review.show_table(review.metrics_table(others))
review.show(review_plots.fig_supervisors(others), "The tracking error ‖x₁‖ of every scenario of this report.")
