"""Looking at runs: the Rerun bridge ``vtpc-viz`` (``bridge``, and ``paint``: what it logs)
and the PNG figures (``plot``: paths.png, overlays, benchmark charts)."""
