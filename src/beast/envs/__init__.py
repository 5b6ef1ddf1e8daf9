"""Simulated environments (extra ``[sim]``): ALOHA on gym-aloha's MuJoCo models.

Importing this package selects a display-free OpenGL backend for MuJoCo (``MUJOCO_GL=egl``,
unless the user chose one, e.g. ``osmesa``) before any submodule imports dm_control.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
if os.environ["MUJOCO_GL"] in ("egl", "osmesa"):
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
