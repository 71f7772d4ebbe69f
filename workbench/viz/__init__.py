"""Viewers: meshcat scenes, the ipywidgets designer panel, plotly dashboards.

The only package that imports meshcat, ipywidgets and plotly; its modules import them lazily so
that ``import workbench.viz`` stays cheap.
"""
