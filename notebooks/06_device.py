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
# # The controller on the device
#
# On the exoskeleton the controller runs at a fixed rate; its encoder has a finite resolution, its
# measurement is noisy, its torque is held between samples and arrives a sample late (issue 12).
# The certificate's sampled check gives $\varepsilon_{\min}$, below which the sampled loop is
# unstable; with $\varepsilon^*$ it bounds the certified $\varepsilon$ window. The simulations here
# run the sampled-data loop (`exo_design.sim.sampled`): the controller in discrete time, the plant
# continuous in between.

# %% tags=["parameters"]
design = "paper"
fast = False

# %%
import exo_design as ex
from exo_design import noise
from exo_design.fmt import fmt
from exo_design.report import review, review_plots

des = ex.load_design(design)
cert = ex.certify_cached(des)
sm = cert["sampled"]

# %% [markdown]
# ## The certified window

# %%
review.show_table(f"""| quantity | value |
|---|---|
| rate, delay, observer discretisation | {fmt(sm['sample_rate'], digits=6)} Hz ({sm['rate_from']}), {sm['delay']} sample(s), {sm['observer']} |
| $\\varepsilon_{{\\min}}$ (sampled loop, both $\\rho$ vertices) | {"none" if sm['eps_min'] is None else fmt(sm['eps_min'], digits=4)} |
| certified $\\varepsilon$ window ({sm['window_proof']}) | {"empty" if sm['window'] is None else f"({fmt(sm['window'][0], digits=4)}, {fmt(sm['window'][1], digits=6)})"} |
""")
review.show_table(review.eps_min_table(des, cert))

# %% [markdown]
# $\varepsilon_{\min}$ scales with the sample period, and a longer delay needs a larger
# $\varepsilon$. The full nonlinear loop agrees with the linear check: with $\varepsilon$ fixed
# at 1.25 $\varepsilon_{\min}$ it converges, at 0.8 $\varepsilon_{\min}$ it blows up, and without
# the delay 0.8 $\varepsilon_{\min}$ is stable again.

# %%
review.show_table(review.eps_min_runs(des, cert, horizon=6.0 if fast else 20.0))

# %% [markdown]
# ## Anti-peaking saturation
#
# The high-gain observer peaks after the start. The shipped `paper-saturated` scenario holds the
# estimates that the law reads within the certified region at the current $\varepsilon$, and the
# command $u$ within 100 rad/s$^2$ (`exo_design.sim.saturation`). The peak torque falls, and once
# the loop is inside the region nothing is clipped.

# %%
h = ["horizon=6.0"] if fast else []
sat_runs = {"paper": ex.simulate(design=des, scenario=ex.load_scenario("paper", h)),
            "paper-saturated": ex.simulate(design=des, scenario=ex.load_scenario("paper-saturated", h))}
review.show_table(review.saturation_table(sat_runs))
review.show(review_plots.fig_saturation(sat_runs), "‖τ‖ over the first 2 s, with and without saturation.")

# %% [markdown]
# ## Noise and resolution against $\varepsilon$ (Remark 5, measured)
#
# The shipped `device` scenario: 1 kHz, one sample of delay, a 16-bit encoder and 5e-5 rad of
# measurement noise, $\varepsilon$ fixed at each point. A small $\varepsilon$ amplifies the
# noise into the torque; a large one tracks badly.

# %%
study = noise.noise_study(des, "device", points=5 if fast else 12)
review.show(review_plots.fig_noise(study), "Steady-state RMS of ‖x₁‖ and ‖τ‖ against ε, the certified window shaded.")
review.show_table(review.noise_table(study))
