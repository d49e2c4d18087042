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
# # Design against baseline
#
# The design under review beside its baseline (`make report DESIGN=a.toml BASELINE=paper`; the
# baseline is `paper` unless set): their certificates, their requirement checks on held-out runs
# and one run of both. The requirements are the shipped `clinical` ones unless set: the
# reach-and-return movement on the device (1 kHz, one sample of delay, a 16-bit encoder, noise),
# over the plant's tolerances, a 5-25 % actuator loss at a time in [4, 6] s, donning offsets (the reference
# starts at the measured pose) and wearers of 45-120 kg with the controller fitted to each (the segments spread
# by 20 %); torques within 90 % of the drives' ratings (15, 140, 35, 5, 5) N m, the tracking error below 1e-2 rad from 1 s on (back
# within it 1 s after the fault), the observer error below 0.1, and the final $\varepsilon$
# certified. `exo-design tune` synthesised the shipped `clinical-tuned` from them.

# %% tags=["parameters"]
design = "paper"
baseline = "paper"
requirements = "clinical"
check_dir = "reports/check"
runs = 100
fast = False

# %%
import exo_design as ex
from exo_design.fmt import fmt, fmt_percent
from exo_design.report import compare, review, review_plots, tune_plots
from exo_design.requirements import load_requirements

req = load_requirements(requirements)
pair = compare.compared_pair(design, baseline)
labels = compare.labels(pair)
n = 6 if fast else int(runs)
seed = req.search.validation_seed
review.show_table(pair.note)

# %% [markdown]
# ## The certificates

# %%
review.show_table(compare.certificate_side_by_side({labels[0]: ex.certify_cached(pair.reviewed).to_dict(),
                                                   labels[1]: ex.certify_cached(pair.baseline).to_dict()}))

# %% [markdown]
# ## The requirements

# %%
review.show_table(review.requirements_table(req))

# %% [markdown]
# ## Both designs on held-out runs
#
# Both designs on the same campaign, drawn with the validation seed (a tune searches on another
# one); a run meets a requirement when its margin is >= 0.

# %%
results = {labels[0]: compare.check_for(req, pair.reviewed, runs=n, seed=seed, check_dir=check_dir),
           labels[1]: compare.check_for(req, pair.baseline, runs=n, seed=seed, check_dir=check_dir)}
review.show_table(compare.check_side_by_side(results))

# %%
worst = compare.worst_run(results[labels[0]])
both = compare.runs_of(req, {labels[0]: pair.reviewed, labels[1]: pair.baseline}, worst, seed=seed)
review.show(review_plots.fig_side_by_side(both, compare.bound_of(req, "tracking"), compare.bound_of(req, "torque")),
            f"Both designs on run {worst} of the held-out campaign (the worst tracking run of {labels[0]}): the "
            "tracking error against its bound, the gain ε, and the largest joint torque over its bound.")

# %% [markdown]
# ## The search behind the reviewed design
#
# When `exo-design tune` produced the reviewed design, its record (beside the design file, or
# shipped with it) shows the search.

# %%
record = review.tune_record(pair.reviewed)
if record is not None:
    summary, trials = record
    s = summary
    review.show_table(f"""| the search | |
|---|---|
| optimiser | {s['optimiser']} |
| seed, population, generations | {s['seed']}, {s['population']}, {s['generations']} |
| candidates evaluated (feasible) | {s['evaluations']} ({s['feasible_candidates']}) |
| search runs per candidate | {s['search_runs']} (stopped at the first miss) |
| smallest {s['objective']} value on the first search run, every other requirement met there | {fmt(s['best_objective_meeting_the_others'], digits=3)} |
| held-out validation when tuned | {', '.join(f"{k}: {fmt_percent(v['fraction'])} of {v['runs']}" for k, v in s['validation'].items())} |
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
    print(f"no tune record beside {pair.reviewed}: the front of its search is not shown")
