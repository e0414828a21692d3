"""Studies: the offline virtual experiment and what is built on it (one grid runner for sweeps,
comparisons and studies; the accuracy study; the paper's figures). Deterministic, no real time."""
