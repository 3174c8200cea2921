"""Tools around the runtime: launcher, plotting, benchmarks, the Rerun bridge."""
