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
# # The patient on the links
#
# The wearer's arm is strapped to the links (issue 33): de Leva's (1996) segments, composed into the arm the
# `[[wearer]]` rows say, carried by the simulated plant and, as the device's setup enters him, by the controller's
# model with de Leva's means (issue 41; the clinical scenario's default wearer is a 75 kg man). This section asks
# what a wearer costs the joints, for which wearers the design holds in simulation and what its certificate
# covers, and how it tracks under a spastic catch (`exo_design.report.patient`; the guide, docs/guide/patient.md).

# %% tags=["parameters"]
design = "paper"
fast = False

# %%
import exo_design as ex
from exo_design.report import patient, review
from exo_design.requirements import load_requirements
from exo_design.sim.scenario import load_scenario

des = ex.load_design(design)
cert = ex.certify_cached(des)
limits = load_scenario("clinical").torque_limits
rho = 0.75  # the clinical scenario's loss at 5 s
wearers = patient.WEARERS[::5] if fast else patient.WEARERS

# %% [markdown]
# ## What a wearer costs the joints
#
# The largest torque that following the clinical reach exactly takes, |M q̈_d + C q̇_d + G| along the reference
# on the plant carrying the wearer, and the same divided by ρ = 0.75 (the scenario's loss at 5 s), against the
# drives' limits (N m; "over": the limit cannot hold the reference after the loss, whatever the controller).

# %%
rows = patient.needed_torques(wearers)
review.show_table(patient.needed_table(rows, limits, rho))

# %%
review.show(patient.needed_figure(rows, limits, rho),
            "The torque following the clinical reach takes on the loaded joints against the wearer's body mass, "
            "fault-free and after the loss to ρ = 0.75, with the bare arm's and the limit.")

# %% [markdown]
# ## Which wearers the drives can serve
#
# Wearers drawn as the clinical requirements draw them (45-120 kg, 1.50-1.95 m, both sexes) with their faults
# (ρ from 0.75 to 0.95 at 4 to 6 s): the share of them whose reference alone needs no more than the requirements'
# torque bounds (90 % of the drives' ratings), before the fault and, divided by ρ, after it. No controller serves
# a wearer beyond the bounds. The drives are rated (15, 140, 35, 5, 5) N m for this population (the clinical
# scenario's header derives the ratings); on the previous (5, 80, 20, 2, 2) N m, 13.3 % of the wearers needed
# more than joint 2's bound.

# %%
req = load_requirements("clinical")
torque_bound = next(r.bound for r in req.requirements if r.kind == "torque")
population = patient.population_need(torque_bound, rho=tuple(req.conditions.rho),
                                     fault_time=tuple(req.conditions.fault_time), draws=40 if fast else 300)
review.show_table(patient.population_table(population))

# %% [markdown]
# ## For which wearers the design holds
#
# The clinical scenario with each wearer on the links, run with the design: the peak torque against the limits
# (the scenario clips at them), ‖x₁‖ from 1 s on against the clinical requirements' 1e-2 rad, and the wearer's
# ranges of motion (AAOS).

# %%
runs = patient.wearer_runs(des, wearers, fast=fast)
review.show_table(patient.envelope_table(runs, cert))

# %% [markdown]
# ## Tracking under a spastic catch
#
# The elbow resists beyond 0.2 rad/s with 8 N m s/rad, four times as hard within 0.1 rad of q₃ = 1 rad (the
# catch), during the clinical reach.

# %%
bare, spastic = patient.spastic_runs(des, fast=fast)
review.show(patient.spastic_figure(bare, spastic),
            "Tracking error and the elbow's torques without and with a spastic catch at the elbow (clinical "
            "scenario).")
