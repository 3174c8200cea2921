"""Per-robot agent: pure planning/control cores (vtpc, fuzzy) and the Zenoh shell around them."""
