# Used by catkin_python_setup(); do not run directly.
from setuptools import setup
from catkin_pkg.python_setup import generate_distutils_setup

setup(**generate_distutils_setup(
    packages=["franka_robot_controller_pi", "franka_robot_controller_pi.controllers"],
    package_dir={"": "src"},
))
