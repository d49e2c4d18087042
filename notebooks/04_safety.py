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
# # Safety
#
# A rehabilitation movement (the `clinical` scenario): a minimum-jerk reach and return within
# human joint ranges, with torque limits, and a 25 % loss of actuator effectiveness at $t = 5$ s.
# The paper's supervisor watches only the estimation error $\|x_1 - \hat x_1\|$; the second kind
# (beyond the paper) also watches the tracking error against a clinical bound, with a floor
# $\varepsilon_{\min}$.

# %% tags=["parameters"]
design = "paper"
runs_dir = "reports/runs"
scenario = "clinical"
fast = False

# %%
import exo_design as ex
from exo_design.fmt import fmt
from exo_design.report import review, review_plots

sc = ex.load_scenario(scenario, ["horizon=6.0"] if fast else [])
both = review.supervisor_comparison(sc, design=ex.load_design(design))
paper_run = review.load_runs(runs_dir, ["paper"], design=ex.load_design(design), fast=fast, horizon=4.5)["paper"]

# %% [markdown]
# ## Both supervisor kinds

# %%
review.show(review_plots.fig_supervisors(both), f"Tracking error of '{sc.name}' under both supervisor kinds.")

# %%
rows = ["| metric | tracking supervisor | estimation supervisor |", "|---|---|---|"]
for key in ("max_x1", "n_switches", "final_eps", "peak_observer_error"):
    rows.append(f"| {key.replace('_', ' ')} | {fmt(both['tracking'].metrics[key], digits=4)} | "
                f"{fmt(both['estimation'].metrics[key], digits=4)} |")
for key in ("max_x1_after", "switches_after"):
    rows.append(f"| {key.replace('_', ' ')} the fault | {fmt(both['tracking'].metrics['faults'][0][key], digits=4)} | "
                f"{fmt(both['estimation'].metrics['faults'][0][key], digits=4)} |")
review.show_table("\n".join(rows))

# %% [markdown]
# ## Torque limits

# %%
review.show(review_plots.fig_torque_limits(both["tracking"], sc.torque_limits),
            "Joint torques (tracking supervisor) against the torque limits (dashed).")

# %% [markdown]
# ## Feasibility: what holding the references needs
#
# Before any controller, following a reference of the clinical conditions exactly takes the torque
# $(\tau_{ff} + \tau_f)/\rho$, $\tau_{ff} = M\ddot q_d + C\dot q_d + G$. The certificate bounds it per joint
# over the region's references, every plant of the Table 1-2 box and the fault set, and gives a
# witness state at which it is attained (`feasibility`). The simulated peaks sit beside it; a peak
# above the need is the controller's transient, a need above the limit is the specification's.

# %%
from exo_design.report import premises as prem

certificate = prem.clinical_certificate()
review.show_table(prem.feasibility_table(certificate["feasibility"], {"tracking supervisor": both["tracking"]}))

# %% [markdown]
# ## The start
#
# The clinical reference starts at the pose the device reads at $t = 0$ (`[reference] start = "measured"`): the
# first segment's minimum-jerk blend begins there, so a donning offset moves the start, not the tracking error.
# The certificate's initial set is then the measurement's error alone: per joint half the encoder's quantum plus
# the noise at 4σ (the requirements' device), $\sqrt{5}\,(\pi/65536 + 4 \cdot 5\cdot 10^{-5}) = 5.5\cdot 10^{-4}$
# rad in norm. A donning offset with the reference's fixed start (the paper's way, 0.0447 rad in norm for 0.02 rad
# per joint) is a simulated stress case: the certificate does not cover it.

# %% [markdown]
# ## The safe set (Remark 5)
#
# What the certificate of `clinical-tuned` on the clinical premises proves about the arm, claim by claim:
# every joint inside the exoskeleton's stops ($q_d \pm$ the certified $\|x_1\|$; the wearer's AAOS ranges of
# motion, the PUMA 560's limits where the table gives none), the rate errors inside the premises' bounds, and the
# computed torque inside its limits. A claim is proven only when the guaranteed set stays in the region the
# premises were derived for.

# %%
review.show_table(prem.safe_set_table(certificate["safe_set"]))

# %% [markdown]
# ## Peaking
#
# A high-gain observer started far from the state peaks: the paper's initial error of several
# radians drives the estimated rates, and the torques, to very large values at the start.

# %%
review.show(review_plots.fig_peaking(paper_run), "The estimated rate errors in the first half second of 'paper'.")
