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
# # Design explorer
#
# Move a slider and the design is certified again (Lemma 1, the LMI, the linear loop and the
# sampled loop at the slider's rate) and simulated for 5 s on the device: the paper's experiment
# sampled at that rate with one sample of delay (the fault at t = 4 s). The table shows the
# certificate's numbers and the run's, the first figure the ε axis (the certified window shaded,
# the switching law's ε_i, the run's final ε), the second the tracking error and ε of the run.
# Each update takes about 0.3 s at 1 kHz (`make bench`, the explorer rows). `make explore`
# opens this notebook in JupyterLab; it is not part of the PDF report. A baseline law's design
# (`design = "clinical-smc"`) gets a factor slider per parameter of its law and the sample rate; it
# is certified by what theory gives its law (`certify_law`).

# %% tags=["parameters"]
design = "paper"
scenario = "paper"
fast = False

# %%
from exo_design.report.explorer import Explorer

explorer = Explorer(design, scenario)
explorer.widget()
