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
# # Against the controllers exoskeletons run
#
# Is the paper's controller worth it? Beside its shipped tune `clinical-tuned`, the controllers the
# literature compares upper-limb exoskeletons with, each shipped as tuned by `exo-design tune` against the
# same clinical requirements with the same budget (a population of 42, 20 generations, 6 search runs per
# candidate): PD with gravity compensation (`clinical-pd`; Takegaki and Arimoto 1981), computed torque with
# PD (`clinical-ct`; Kelly, Santibanez and Loria, ch. 10), sliding mode with a boundary layer
# (`clinical-smc`; Slotine and Sastry 1983) and Slotine-Li adaptive control (`clinical-sl`; Slotine and
# Li 1987). Each baseline takes its rates from a first-order filtered derivative of the encoder, whose cutoff
# the tune chose; the paper's law from its high-gain observer. All run on the device: 1 kHz, one sample of
# delay, a 16-bit encoder and 5e-5 rad of noise, with the drives clipping at their ratings.

# %% tags=["parameters"]
requirements = "clinical"
check_dir = "reports/check"
runs = 100
fast = False

# %%
from exo_design.report import laws, review
from exo_design.requirements import load_requirements

req = load_requirements(requirements)
n = 2 if fast else int(runs)
seed = req.search.validation_seed
bound, settle = laws.tracking_window(req)
ratings = laws.torque_ratings(req)
results = laws.checks(req, runs=n, seed=seed, check_dir=check_dir, workers=0 if fast else None)
nominal = laws.nominal_runs(req)

# %% [markdown]
# ## The requirements on held-out runs
#
# The five designs on the same campaign, drawn with the validation seed (the tunes searched on another):
# the fraction of the runs meeting each requirement. "Certified" asks for the paper's run certificate (the
# final ε in the certified window, with derived premises that hold on the run); no design here meets it (the
# shipped clinical-tuned assumes its premises, and the baselines' certificates are below), so no run meets
# every requirement, and the row above it counts what the runs simulate.

# %%
review.show_table(laws.pass_table(results))

# %% [markdown]
# Per wearer stratum (sex and body mass), the fraction of the runs meeting every simulated requirement:

# %%
review.show_table(laws.strata_table(results))

# %% [markdown]
# ## Peak torque per joint
#
# The largest |τ_i| of each joint over the held-out runs (N m), against the bound of the requirements
# (90 % of the drives' ratings):

# %%
review.show_table(laws.torque_table(results, ratings))

# %% [markdown]
# ## Through the actuator loss
#
# The clinical scenario itself (the 75 kg wearer, an actuator losing 25 % of its effectiveness at 5 s) with
# each design: the tracking error before the fault, after it, and how long it stays above the bound.

# %%
review.show_table(laws.fault_table(nominal, bound, settle, ratings))
review.show(laws.fig_through_fault(nominal, bound, ratings),
            "Every law through the actuator loss at 5 s (dotted): the tracking error against its bound (dashed), "
            "and the largest joint torque over its bound (90 % of its rating). The fixed-gain laws without an "
            "integral action settle to an offset after the loss; the paper's law raises its gain.")

# %% [markdown]
# ## Sensitivity to measurement noise
#
# The same run at four levels of encoder noise (the standard deviation at every sample; 5e-5 rad is the
# clinical device's): the steady tracking error before the fault (rad), then the peak torque over its
# bound. The paper's law differentiates through its observer, whose gain 1/ε amplifies the noise; the
# baselines through their filters.

# %%
review.show_table(laws.noise_table(laws.noise_rows(req, levels=laws.NOISE_LEVELS[:1] if fast else
                                                   laws.NOISE_LEVELS)))

# %% [markdown]
# ## What each certificate proves
#
# Each design certified on the clinical conditions' derived premises (the constants over the whole Table 1-2
# box, ρ in [0.6, 1.2], the clinical region): the paper's by its certificate, each baseline by what theory
# gives its law (`exo-design certify`, docs "Control laws"). Computed torque's bound comes from an LMI on the
# same premises; sliding mode's from its reaching condition, with the uncertainty F_j bounded by the premises'
# rows and the controller's Coriolis term; Slotine-Li's claim needs the exact structure. PD's claims speak of a
# hold (its other claims): the equilibrium's offset, and the set-point's convergence, which needs the measured
# rate. No baseline's claim covers the drives' limits or the sampled loop; the paper's certificate covers the
# sampled loop above its ε_min.

# %%
review.show_table(laws.certificate_table())

# %% [markdown]
# ## The finding

# %%
review.show_table(laws.verdict_sentence(results, nominal, bound, settle, ratings))
