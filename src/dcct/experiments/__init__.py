"""Experiments: Table 1's metrics, sweeps and reports."""
