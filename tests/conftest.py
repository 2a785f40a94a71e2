"""Suite-wide settings."""

import os

# MPC planners default to compiling their CasADi functions in a background thread
# (`planners.mpc.compiled`); across the suite's many problems that would only keep a CI
# core busy with gcc. The interpreted path gives the same numbers, and the compiled
# path's own tests (tests/mpc/test_compiled.py, test_fast_paths_closed_loop.py) ask for
# it explicitly.
os.environ.setdefault("SH_GYM_BACKGROUND_COMPILE", "0")
