"""slipkit: controlling slip with touch.

* Paper 000 (Stepputtis & Ben Amor): pivot a grasped object under gravity and stop it at
  a target angle, with a deep predictive model of its rotation from 4x7 tactile pads.
* Paper 001 (Cabrera, Iyer & Tummala): detect touch and slip with an underactuated hand,
  tighten just enough, and tell rigid from deformable objects from the motor load.

Worlds are simulated in MuJoCo out of the box, behind interfaces a real robot can implement.
"""

import os as _os

# Off-screen rendering (trial videos) needs an OpenGL platform chosen before MuJoCo is first
# imported; without a display, EGL is the one that works headless. A user's MUJOCO_GL wins.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"

__version__ = "0.1.0"
