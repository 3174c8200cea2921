"""Running a scenario: ``vtpc-run`` and its launch manifests, the child-process handling
under them, ``vtpc-router`` with its secure-profile checks, and the in-process lockstep
runner (the same run without processes or Zenoh)."""
