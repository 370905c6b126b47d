"""Unit tests run without a roscore.  Inside ./env.sh the package comes from the catkin
devel space (with its generated messages); outside it, fall back to the source tree."""

import importlib.util
import os
import sys

_HERE = os.path.dirname(os.path.abspath(__file__))
_SRC = os.path.join(os.path.dirname(os.path.dirname(_HERE)), "src")
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)
if importlib.util.find_spec("franka_robot_controller_pi") is None:
    sys.path.insert(0, _SRC)
