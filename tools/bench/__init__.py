"""``vtpc-bench``: the paper's Tables III and IV, the scale benchmark, the fault soak and the
scenario suite."""
