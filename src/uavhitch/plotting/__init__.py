"""Figures: pricing curves (paper Figs. 2–4), networks and plans.

matplotlib is imported inside the plotting functions with the non-interactive Agg
backend, so importing uavhitch never needs a display.
"""
