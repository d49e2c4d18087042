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
# # Tuned design
#
# `exo-design tune` synthesises a design from a requirements file: the conditions the design must
# survive, the requirements and the decision variables (issue 13). The shipped requirements
# `clinical` ask for the reach-and-return movement on the device (1 kHz, one sample of delay, a
# 16-bit encoder, noise), over the plant's tolerances, a 5-25 % actuator loss at a time in
# [4, 6] s and donning offsets: torques within 90 % of the drives' ratings, the tracking error
# below 1e-2 rad from 1 s on (back within it 1 s after the fault), the observer error below 0.1,
# and the final $\varepsilon$ certified. This section checks the tuned design and `paper` on
# runs that the search never saw.

# %% tags=["parameters"]
design = "paper"
tuned = "clinical-tuned"
requirements = "clinical"
runs = 100
fast = False

# %%
import exo_design as ex
from exo_design import review, tune_plots
from exo_design.requirements import check_design, load_requirements

req = load_requirements(requirements)
tuned_name = tuned if design == "paper" else design  # the report's own design, when it is not paper
record = review.tune_record(tuned_name)
n = 10 if fast else int(runs)

# %% [markdown]
# ## The requirements

# %%
review.show_table(review.requirements_table(req))

# %% [markdown]
# ## Paper against tuned, on held-out runs
#
# Both designs on the same campaign, drawn with the validation seed (the search used another
# one); a run meets a requirement when its margin is >= 0.

# %%
results = {label: check_design(req, ex.load_design(d), runs=n, seed=req.search.validation_seed)
           for label, d in (("paper", "paper"), ("tuned", tuned_name))}
review.show_table(review.check_side_by_side(results))

# %%
if record is not None:
    summary, trials = record
    s = summary
    review.show_table(f"""| the search | |
|---|---|
| optimiser | {s['optimiser']} |
| seed, population, generations | {s['seed']}, {s['population']}, {s['generations']} |
| candidates evaluated (feasible) | {s['evaluations']} ({s['feasible_candidates']}) |
| search runs per candidate | {s['search_runs']} (stopped at the first miss) |
| smallest {s['objective']} value on the first search run, every other requirement met there | {s['best_objective_meeting_the_others']:.3g} |
| held-out validation when tuned | {', '.join(f"{k}: {100 * v['fraction']:.0f} % of {v['runs']}" for k, v in s['validation'].items())} |
""")
    review.show(tune_plots.fig_front(summary, trials),
                "The front: peak torque (over its bound, worst joint) against the tracking error on the first search "
                "run (the same conditions for every candidate), for every candidate that met the observer and "
                "certified requirements there; the tuned design starred, the paper's 0.1 mm bound dash-dotted.")
    review.show(tune_plots.fig_margins(summary),
                "The validation when the design was tuned: the worst margin of each requirement over the held-out "
                "runs, and the runs meeting it, paper against tuned.")
    review.show(tune_plots.fig_convergence(summary),
                "Convergence: the best feasible objective and the number of feasible candidates, per generation.")
else:
    print(f"no tune record beside {tuned_name}: the front is not shown")
