"""Simulated environments (extra ``[sim]``): ALOHA on gym-aloha's MuJoCo models.

Importing this package selects a display-free OpenGL backend for MuJoCo before any submodule
imports dm_control: the user's ``MUJOCO_GL`` if set, else EGL, else OSMesa where only OSMesa
is installed (``apt-get install libosmesa6``).
"""

import os
from ctypes.util import find_library

if "MUJOCO_GL" not in os.environ:
    os.environ["MUJOCO_GL"] = "osmesa" if find_library("OSMesa") and not find_library("EGL") else "egl"
if os.environ["MUJOCO_GL"] in ("egl", "osmesa"):
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
