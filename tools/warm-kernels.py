#!/usr/bin/env python3
"""Compile the 1 kHz kernels into numba's on-disk cache (``make build`` runs this), so that the first
franka_control of a fresh checkout starts in about a second instead of compiling for ~6 s.

Building the simulated robot is enough: ``FrankaSimHW.warm_kernels`` calls every kernel once with the
argument types of the cycle (numba compiles it there the first time, and loads it from the cache after).
Without numba (or with FRANKA_PI_JIT=0) it says so and does nothing.
"""

import sys
import time


def main() -> int:
    from franka_robot_controller_pi.hardware import compiled

    if not compiled.ENABLED:
        print("warm-kernels: numba is not in use (not installed, or FRANKA_PI_JIT=0): nothing to compile")
        return 0
    from franka_robot_controller_pi.hardware.franka_sim_hw import FrankaSimHW, SimConfig

    t0 = time.perf_counter()
    FrankaSimHW(SimConfig()).close()
    print(f"warm-kernels: compiled kernels cached ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
