"""``vtpc-bench``: the paper's Tables III and IV, the scale benchmark, the fault soak, the
scenario suite and experiment sweeps."""
