"""colcon (ament_python) build of the ROS 2 package ``omni_camera`` from this folder alone.

Everything is declared in setup.cfg beside this file; its ``package_dir`` makes this folder the
package. The root pyproject.toml installs all packages together and also ships this file as the
module ``omni_camera.setup``, whose import must do nothing.
"""

from setuptools import setup

if __name__ == "__main__":
    setup()
