"""The report side of exo_design: what a reviewer reads.

The top layer below the command line (model -> design -> simulation -> campaign/tune -> report):
its modules draw on every layer below and nothing below draws on them.

- :mod:`.typeset`: one number formatter and the tables (Markdown in a notebook, LaTeX in the PDF);
- :mod:`.summary`: the executive summary that opens the PDF;
- :mod:`.compare`: a design beside its baseline;
- :mod:`.explorer`: the interactive design explorer (ipywidgets);
- :mod:`.review`, :mod:`.claims`, :mod:`.tables`: the numbers behind the review notebooks;
- :mod:`.plotting`, :mod:`.review_plots`, :mod:`.campaign_plots`, :mod:`.tune_plots`: figures;
- :mod:`.pdf` (``python -m exo_design.report``): the notebooks rendered to the PDF.
"""
