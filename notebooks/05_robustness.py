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
# # Robustness
#
# A certificate rests on bounds; the campaign shows the design across the spread of the real
# parameters and faults. Every run samples the plant's constants uniformly within the tolerances
# of Tables 1–2, moves the fault to a random time, draws its levels (ρ, friction) and perturbs the
# initial joint angles; the runs execute on Dask and are seeded per run, so the results do not
# depend on the number of workers.

# %% tags=["parameters"]
campaign = "paper-tolerances"
runs = 100
campaign_dir = "reports/campaign"
fast = False

# %%
from exo_design.campaign import campaign_table, load_campaign, load_rows, run_campaign
from exo_design.fmt import fmt, fmt_percent
from exo_design.report import campaign_plots, review

camp = load_campaign(campaign, [f"runs={4 if fast else runs}"] + (["scenario_set=['horizon=7.0']"] if fast else []))
rows = load_rows(campaign_dir, camp) if not fast else run_campaign(camp, campaign_dir + "-fast", workers=0)
table, summary = campaign_table(rows)

# %%
review.show_table(f"""| quantity | value |
|---|---|
| campaign | {camp.name}: {camp.description} |
| runs | {summary.runs} ({summary.failed} failed) |
| within the 0.1 mm bound over the last 5 s | {fmt_percent(summary.within_bound, digits=1)} |
| final ε (min, median, max) | {fmt(summary.eps_reached[0], digits=4)}, {fmt(summary.eps_reached[1], digits=4)}, {fmt(summary.eps_reached[2], digits=4)} |
| certified ε* | {fmt(summary.eps_star, digits=4)}; {fmt_percent(summary.below_eps_star)} of the runs end below it |
| worst runs (max ‖x₁‖ over the last 5 s) | {", ".join(f"{i}: {fmt(v, digits=3)} rad" for i, v in summary.worst)} |
""")

# %%
review.show(campaign_plots.fig_error_distribution(table, summary),
            "Distribution of the steady-state tracking error over the runs, with the 0.1 mm bound.")
review.show(campaign_plots.fig_torque_distribution(table, summary), "Distribution of the peak torque over the runs.")
review.show(campaign_plots.fig_eps_reached(table, summary), "The ε each run ends with, against the certified ε*.")
review.show(campaign_plots.fig_worst_runs(table, summary),
            "The steady-state error against the varied fault inputs; the worst runs are starred.")
