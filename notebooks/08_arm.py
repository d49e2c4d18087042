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
# # Another arm, given only as URDF
#
# The package reads any serial arm from its robot description (issues 15 and 24). The
# shipped second arm (`exo_design/data/arms/second_arm.urdf`) is a made-up seven-joint arm with
# what a CAD export has: turned and offset joint frames, a skew axis, a prismatic joint (an
# adjustable upper arm) and a continuous one, full inertia tensors with their own frames, a fixed
# hand. Its model is derived exactly from the URDF and agrees with Pinocchio's within 1e-10 at 50
# random states (the test suite). Here the paper's design is certified for it and run on the
# paper's experiment: the plant is the arm, the controller's model the same arm with its
# constants off (masses +5 %, inertias -5 %, rotor inertias +10 %). The exact derivation is the
# audit's ground truth; the loop runs the recursive algorithms (RNEA for the computed torque, ABA
# for the plant; `exo_design.model.recursive`), which equal it to 1e-12 and cost O(n) per call.
# Bodies that hang off the chain (a gripper's fingers, a sensor) are lumped into the link that
# carries them, and the note under the chain's table says which.

# %% tags=["parameters"]
scenario = "second-arm"
baseline = "paper"
fast = False

# %%
import exo_design as ex
from exo_design.model.chain import chain_of
from exo_design.report import arm, review, review_plots
from exo_design.sim import load_scenario

sc = load_scenario(scenario)
model = ex.build_model("links", links=sc.plant_arm[0], tip=sc.plant_arm[1], locked=sc.plant_arm[2])
chain = chain_of(model.links)
certs = {baseline: ex.certify_cached(baseline), sc.design.name: ex.certify_cached(sc.design)}
run = review.load_runs(None, [scenario], fast=fast, horizon=6.0 if fast else None)[scenario]

# %% [markdown]
# ## The chain

# %%
review.show_table(arm.chain_table(chain))

# %% [markdown]
# ## What n does to the certificate
#
# The number of joints comes from the arm: $n$ enters
# $\sigma = 2\sqrt{n}\,\|P_K\| + 4\sqrt{n}\,\|K\|\,\|P_K\|\,\|P_L\|$ and the $\sqrt{n}$ terms of
# $T(\varepsilon)$ in Lemma 1, so the same gains certify a smaller $\varepsilon^*$ on seven
# joints. The LMI is per joint (a rotation of joint space maps admissible uncertainties to
# admissible ones), so its limit does not change with $n$.

# %%
review.show_table(arm.n_table(certs))

# %% [markdown]
# ## The paper's experiment on the second arm

# %%
review.show_table(arm.run_table(run))
review.show(review_plots.fig_tracking_all(run), f"Second arm ({run.scenario}): every joint against its reference "
            "(grey), the fault at 4 s (dashed). Joint 3 is prismatic (m).")

# %% [markdown]
# ## Dynamics that scale with the joints
#
# The closed forms of the derivation grow quickly with the chain (about 200 000 operations for
# this arm's closed loop), so the loop runs the recursive algorithms instead. On generated chains
# of n joints (`exo_design.model.examples`: skew axes, turned frames, full inertias, a prismatic
# joint in every fifth place), the operations of one call and its time in casadi's virtual
# machine, measured when this report was built. `make bench --only scaling` times the same
# functions generated as C, the closed-loop step and Pinocchio's `aba` and `rnea` beside them.

# %%
from exo_design.model.examples import scaling_rows

rows = scaling_rows(batch=500 if fast else 2000)
review.show_table(arm.scaling_table(rows))
review.show(review_plots.fig_scaling(rows), "The recursive dynamics against the number of joints (log-log): "
            "operations (left) and time per call in casadi's VM (right); the dashed line has slope 1.")
