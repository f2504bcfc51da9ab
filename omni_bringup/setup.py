"""colcon (ament_python) build of the ROS 2 package ``omni_bringup`` from this folder alone.

The repository root's pyproject.toml installs all packages together; this file lets an ordinary
colcon workspace build the package by itself: the folder is the package (``package_dir`` maps
``omni_bringup`` to ".").
"""

from glob import glob

from setuptools import setup

PACKAGE = "omni_bringup"
DESCRIPTION = (
    "Bringup of omni-soccer: launcher (omni-launch), omni-node, match runner, "
    "configs."
)

# Only when run as a script (by colcon, pip or setuptools); the root install also ships this
# file as the module ``omni_bringup.setup``, whose import must do nothing.
if __name__ == "__main__":
    setup(
        name=PACKAGE,
        version="0.1.0",
        packages=[PACKAGE],
        package_dir={PACKAGE: "."},
        package_data={PACKAGE: ["config/*.yaml"]},
        data_files=[
            ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
            (f"share/{PACKAGE}", ["package.xml"]),
            (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        ],
        install_requires=["setuptools"],
        zip_safe=True,
        maintainer="omni-soccer maintainers",
        maintainer_email="maintainers@omni-soccer.org",
        description=DESCRIPTION,
        license="Apache-2.0",
        entry_points={
            "console_scripts": [
                "omni-node = omni_bringup.node_main:main",
                "omni-launch = omni_bringup.launcher:main",
            ],
        },
    )
