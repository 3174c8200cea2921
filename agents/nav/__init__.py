"""vtpc-nav: the layers of the default navigation stack (agents/planners/nav.py composes them)."""
