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
# # Gains and certificate
#
# The controller $u = K(\varepsilon)\hat x$ with the observer of eq. (3); Lemma 1 certifies every
# $\varepsilon$ below $\varepsilon^*$, the first $\varepsilon$ at which its matrix $T(\varepsilon)$
# stops being positive definite, in the worst case over $\rho \in [\rho_{\min}, \rho_{\max}]$ and
# every uncertainty rate $c' \in [0, c]$. Beside it, a quadratic-stability LMI (S-procedure, one
# $P$ over the $\rho$ vertices) certifies each $\varepsilon$ it holds evidence for; its
# $\varepsilon^*_{\mathrm{LMI}}$ is the first $\varepsilon$ of its scan at which the verified LMI
# fails. The design's `[check] by` says which proof decides the verdict.

# %% tags=["parameters"]
design = "paper"
fast = False

# %%
import numpy as np

import exo_design as ex
from exo_design.fmt import fmt
from exo_design.report import review, review_plots

des = ex.load_design(design)
from exo_design.report import premises

cert = ex.certify_cached(des)
n = 12 if fast else 60

# %% [markdown]
# ## The certificate

# %%
g, nm, sw, lc, lmi, sm = (cert["gains"], cert["norms"], cert["switching"], cert["linear_check"], cert["lmi"],
                          cert["sampled"])
review.show_table(f"""| quantity | value |
|---|---|
| design | {des.name} ({des.source}) |
| poles of $A_K$, $A_L$ (per joint) | {", ".join(f"{fmt(z[0], digits=4)} ± {fmt(abs(z[1]), digits=3)}j" if z[1] else f"{fmt(z[0], digits=4)}" for z in cert['eigenvalues']['A_K'])}; {", ".join(f"{fmt(z[0], digits=4)} ± {fmt(abs(z[1]), digits=3)}j" if z[1] else f"{fmt(z[0], digits=4)}" for z in cert['eigenvalues']['A_L'])} |
| controller gains $k_1, k_2$ | {fmt(g['k1'], digits=6)}, {fmt(g['k2'], digits=6)} |
| observer gains $l_1, l_2$ | {fmt(g['l1'], digits=6)}, {fmt(g['l2'], digits=6)} |
| $\\|P_K\\|$, $\\|P_L\\|$, $\\|K\\|$ | {fmt(nm['P_K'], digits=6)}, {fmt(nm['P_L'], digits=6)}, {fmt(nm['K'], digits=6)} |
| $M$, $m$ | {fmt(cert['M'], digits=6)}, {fmt(cert['m'], digits=6)} |
| $\\sigma$ | {fmt(cert['sigma'], digits=6)} |
| Lyapunov residual | {fmt(cert['lyapunov_residual'], digits=2)} |
| $\\varepsilon^*$ (casadi) | {fmt(cert.eps_star, digits=6)} |
| $\\varepsilon^*$ (closed form) | {fmt(cert['eps_star_closed_form'], digits=6)} (relative difference {fmt(cert['eps_star_relative_difference'], digits=1)}) |
| worst case $\\rho$, $c'$ | {fmt(cert['worst_rho'], digits=6)}, {fmt(cert['worst_c'], digits=6)} |
| $d$ | {fmt(cert['d'], digits=6)}{' (optimised)' if cert['d_optimized'] else ''} |
| switches to reach $\\varepsilon^*$ | {sw['switches_to_certified']} (from $\\varepsilon_0$ = {fmt(sw['eps0'], digits=6)}, $a$ = {fmt(sw['a'], digits=6)}) |
| dead zone $2M\\varsigma$ | {fmt(sw['dead_zone_constant'], digits=6)} |
| what the verdict rests on | {premises.rests_on(cert.to_dict())} |
| linear loop: largest stable $\\varepsilon$ | {"stable for every eps scanned" if lc['eps_max_stable'] is None else fmt(lc['eps_max_stable'], digits=4)} |
| $\\varepsilon^*_{{\\mathrm{{LMI}}}}$ | {fmt(cert.eps_star_lmi, digits=6)} (relative resolution {lmi['resolution']}, {len(lmi['failures'])} solver failure(s) recorded) |
| switches to an $\\varepsilon$ certified by the LMI | {lmi['switches_to_certified']} |
| sampled loop ({fmt(sm['sample_rate'], digits=6)} Hz, {sm['rate_from']}; delay {sm['delay']}; {sm['observer']} observer) | $\\varepsilon_{{\\min}}$ = {"none (stable over the scan)" if sm['eps_min'] is None else fmt(sm['eps_min'], digits=4)} |
| certified $\\varepsilon$ window ({sm['window_proof']}) | {"empty" if sm['window'] is None else f"({fmt(sm['window'][0], digits=4)}, {fmt(sm['window'][1], digits=6)})"} |
| verdicts | Lemma 1: {cert.verdicts['lemma1']}; LMI: {cert.verdicts['lmi']} |
| verdict (by {cert['certified_by']}) | **{cert.verdict}** |
""")
review.show_table("\n".join(f"- {r}" for r in cert.reasons))

# %% [markdown]
# ## The LMI's evidence, and the certified tracking bound
#
# For each $\varepsilon$ of the switching sequence the LMI covers (and $\varepsilon^*_{\mathrm{LMI}}$):
# the evidence's margin (the equilibrated float64 eigenvalue check, above $10^{-9}$); the eventual
# bound on $|x_1|$ for the design's bias $v$ from the same $P$, which is chosen for the decay margin
# (the stability claims); the bound of the guarantee's own SDP, the invariant ellipsoid of smallest
# $x_1$ extent for the same premises (`exo_design.design.lmi.tight`, checked in float64 like the
# LMI); and the largest $|x_1|$ of the linear loop simulated under the worst constant admissible
# deltas (linear-plus-bias deltas at the $\rho$ vertices): each bound's distance from a worst case
# that is actually reached.

# %%
review.show_table(review.lmi_evidence_table(des, cert))

# %% [markdown]
# ## The Lyapunov matrices (one joint's 2 x 2 block; the 10 x 10 matrices are these times $I_5$)

# %%
from exo_design.design.gains import design_gains
from exo_design.design.lemma1 import solve_lyapunov

ly = solve_lyapunov(design_gains(des))
idx = np.ix_([0, 5], [0, 5])
review.show_table("| | $P_K$ | $P_L$ |\n|---|---|---|\n" + "\n".join(
    f"| row {i + 1} | {fmt(ly.P_K[idx][i, 0], digits=6)}, {fmt(ly.P_K[idx][i, 1], digits=6)} | {fmt(ly.P_L[idx][i, 0], digits=6)}, "
    f"{fmt(ly.P_L[idx][i, 1], digits=6)} |" for i in range(2)))

# %% [markdown]
# ## $T(\varepsilon)$ and $\varepsilon^*$

# %%
eps = np.geomspace(cert.eps_star / 100, cert.eps_star * 30, 10 * n)
T11, T22, det = review.t_minors(cert, eps)
review.show(review_plots.fig_t_minors(eps, T11, T22, det, cert.eps_star),
            "Leading minors of T(ε) at the worst case; T is positive definite left of ε*.")

# %%
d = np.geomspace(*(des.d_bounds or (cert["d"] / 100, cert["d"] * 100)), 2 * n)
review.show(review_plots.fig_eps_vs_d(d, review.eps_star_vs_d(des, cert, d), cert["d"]),
            "Worst-case ε* against the weight d of the observer's Lyapunov function.")

# %%
c = np.linspace(0.0, max(des.c, 1e-9), n)
rho = np.linspace(des.rho_min, des.rho_max, n)
review.show(review_plots.fig_eps_map(c, rho, review.eps_star_map(cert, c, rho), (cert["worst_c"], cert["worst_rho"])),
            "ε* over the uncertainty box (c′, ρ) at the certified d; the star marks the worst case.")

# %% [markdown]
# ## How conservative are the certificates?
#
# Beyond the paper: the linear closed loop (double integrator with input gain $\rho$, the
# observer, $u = K(\varepsilon)\hat x$, and the admissible linear uncertainties
# $\delta = c(\pm x_1 \pm x_2)$) against Lemma 1 and the LMI, as the uncertainty rate grows. No
# certificate for the class can pass the linear limit.

# %%
rates = np.linspace(0.05, 2.0, 6 if fast else 14)
lemma, lmi_eps, lin = review.linear_vs_lemma(des, rates)
review.show(review_plots.fig_linear_vs_lemma(rates, lemma, lmi_eps, lin),
            "Lemma 1's ε*, the LMI's ε*_LMI and the largest ε for which the linear loop is stable, over the rate c.")
