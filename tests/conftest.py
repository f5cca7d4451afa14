"""Shared test set-up: offscreen rendering through EGL, no rerun analytics."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("RERUN_ANALYTICS", "0")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the CLI does: tiny matrices, no BLAS threads
