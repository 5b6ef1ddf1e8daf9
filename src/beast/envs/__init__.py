"""Simulated environments (extra ``[sim]``): ALOHA on gym-aloha's MuJoCo models.

Importing this package selects a display-free OpenGL backend for MuJoCo before any submodule
imports dm_control: the user's ``MUJOCO_GL`` if set, else EGL, else OSMesa where only OSMesa
is installed (``apt-get install libosmesa6``). With EGL it imports Triton first where it is
installed (see below).
"""

import importlib.util
import os
from ctypes.util import find_library

if "MUJOCO_GL" not in os.environ:
    os.environ["MUJOCO_GL"] = "osmesa" if find_library("OSMesa") and not find_library("EGL") else "egl"
if os.environ["MUJOCO_GL"] in ("egl", "osmesa"):
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
if os.environ["MUJOCO_GL"] == "egl" and importlib.util.find_spec("triton") is not None:
    # Triton imported after MuJoCo's EGL setup kills the process (SIGSEGV, no message): torchvision imports it
    # through torch, so `beast eval` of a LeRobot checkpoint died in LeRobot 0.7's environment (CUDA torch 2.14,
    # triton 3.8; `MUJOCO_GL=egl python -c "import dm_control.mujoco; import torchvision"`). Imported first, it
    # does not. CPU builds of torch come without triton: nothing happens there.
    import triton  # noqa: F401
