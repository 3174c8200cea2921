"""Looking at runs: the Rerun bridge ``vtpc-viz`` (``bridge``, and ``paint``: what it logs)
and the figures, drawn with matplotlib as PNG + PDF (``figure``: the one set-up; ``plot``:
paths.png and the overlays; ``charts``: the benchmark charts; ``palette``: the colours)."""
