"""Analysis of recorded runs: run data, metrics, figures and comparison."""
