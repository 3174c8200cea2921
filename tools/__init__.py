"""Tools around the runtime, one package per product: ``launch`` (start and stop processes),
``viz`` (the Rerun bridge and the figures), ``bench`` (``vtpc-bench``); ``scenario_cli`` is
``vtpc-scenario``, a command of its own over ``world``'s scenario code."""
