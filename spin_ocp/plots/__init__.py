"""Figures (matplotlib, headless). Matplotlib is imported only inside the plot functions; every
figure carries the caller's provenance label (e.g. "SYNTHETIC data (not Wamira)")."""
