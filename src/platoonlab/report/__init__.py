"""Render a run folder into PNG plots and a self-contained report.html."""
