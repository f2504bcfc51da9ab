"""colcon (ament_python) build of the ROS 2 package ``role_engine`` from this folder alone.

The repository root's pyproject.toml installs all packages together; this file lets an ordinary
colcon workspace build the package by itself: the folder is the package (``package_dir`` maps
``role_engine`` to ".").
"""

from setuptools import setup

PACKAGE = "role_engine"
DESCRIPTION = "Role Engine and Behaviour layer: roles turned into behaviours and trajectories."

# Only when run as a script (by colcon, pip or setuptools); the root install also ships this
# file as the module ``role_engine.setup``, whose import must do nothing.
if __name__ == "__main__":
    setup(
        name=PACKAGE,
        version="0.1.0",
        packages=[PACKAGE],
        package_dir={PACKAGE: "."},
        data_files=[
            ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
            (f"share/{PACKAGE}", ["package.xml"]),
        ],
        install_requires=["setuptools"],
        zip_safe=True,
        maintainer="omni-soccer maintainers",
        maintainer_email="maintainers@omni-soccer.org",
        description=DESCRIPTION,
        license="Apache-2.0",
        entry_points={
            "console_scripts": [],
        },
    )
