#!/usr/bin/env python3
"""Compile the 1 kHz kernels into numba's on-disk cache (``make build`` runs this), so that the first
franka_control of a fresh checkout starts in about a second instead of compiling for ~6 s.

Runs the simulated arm through the paths that call them, with the argument types the node passes:
joint position and velocity commands (the FCI sample and the tracking cycle), the model's inverse
dynamics, mass matrix and gravity.  Without numba (or with FRANKA_PI_JIT=0) it says so and does nothing.
"""

import sys
import time


def main() -> int:
    from franka_robot_controller_pi.hardware import compiled

    if not compiled.ENABLED:
        print("warm-kernels: numba is not in use (not installed, or FRANKA_PI_JIT=0): nothing to compile")
        return 0
    import numpy as np

    from franka_robot_controller_pi.hardware.franka_sim_hw import FrankaSimHW, SimConfig
    from franka_robot_controller_pi.hardware.hardware_interface import (
        POSITION_JOINT_INTERFACE,
        VELOCITY_JOINT_INTERFACE,
        ControllerInfo,
        InterfaceResources,
    )
    from franka_robot_controller_pi.panda.limits import JOINT_NAMES

    t0 = time.perf_counter()
    hw = FrankaSimHW(SimConfig())
    try:
        k = 0
        for iface in (POSITION_JOINT_INTERFACE, VELOCITY_JOINT_INTERFACE):
            handles = [hw.get(iface).get_handle(n) for n in JOINT_NAMES]
            hw.read(k * 1e-3, 1e-3)
            ctrl = ControllerInfo("warm", "warm/" + iface, [InterfaceResources(iface, frozenset(JOINT_NAMES))])
            hw.do_switch([ctrl], [])
            for _ in range(20):
                hw.read(k * 1e-3, 1e-3)
                for h in handles:
                    h.set_command(h.get_position() if iface == POSITION_JOINT_INTERFACE else 0.0)
                hw.write(k * 1e-3, 1e-3)
                hw.step()
                k += 1
            hw.do_switch([], [ctrl])
        q = np.array(hw.robot_state.q)
        hw.model.mass(q)
        hw.model.gravity(q, gravity_earth=[0.0, 0.0, -9.81])
        hw.model.coriolis(q, np.zeros(7))
    finally:
        hw.close()
    print(f"warm-kernels: compiled kernels cached ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
