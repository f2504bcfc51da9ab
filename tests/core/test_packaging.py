"""Every package folder is also a ROS 2 package an ordinary colcon workspace can build.

Checks each folder's ``package.xml`` (parses with catkin_pkg, right name, internal dependencies
exist) and that every sibling package, ROS interface package or known Python library that the
folder's modules import is declared as a dependency, so an import without a ``package.xml``
entry fails here rather than in somebody's colcon workspace. Also checks the colcon build files
beside it (``setup.py``, the ``setup.cfg`` that declares the package, the ament resource marker)
and that the repository root stays invisible to colcon (a package there would hide the nested
ones).
"""

from __future__ import annotations

import ast
import configparser
import re
import sys
from pathlib import Path

import pytest
from catkin_pkg.package import Package, parse_package

ROOT = Path(__file__).resolve().parent.parent.parent

#: the Python package folders; each is also an ament_python package of the same name
PYTHON_PACKAGES = (
    "omni_runtime",
    "omni_kinematics",
    "omni_control",
    "omni_vision",
    "omni_localization",
    "omni_kicker",
    "world_model",
    "ai_core",
    "role_engine",
    "sim_bridge",
    "motor_board",
    "omni_camera",
    "omni_bringup",
    "team_link",
)
#: folder -> ROS package name of the interface packages (ament_cmake)
INTERFACE_PACKAGES = {"msgs": "omni_msgs", "msgs/tf2_msgs": "tf2_msgs"}
#: every package of this repository, by ROS package name -> folder
REPO_PACKAGES = {name: name for name in PYTHON_PACKAGES} | {
    name: folder for folder, name in INTERFACE_PACKAGES.items()
}
#: names that, as imports or dependencies, must be packages of this repository
INTERNAL = set(PYTHON_PACKAGES) | {"omni_msgs"}

#: imported top-level module -> rosdep key (third-party Python libraries)
PYTHON_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "cv2": "python3-opencv",
    "matplotlib": "python3-matplotlib",
    "serial": "python3-serial",
    "pybullet": "python3-pybullet-pip",
    "filterpy": "python3-filterpy-pip",
    # mcap / mcap_ros2 have no rosdep key yet: not checked
}
#: imported ROS packages whose module name is their package name
ROS_MODULES = {
    "rclpy",
    "builtin_interfaces",
    "rcl_interfaces",
    "rosidl_parser",
    "rosidl_runtime_py",
    "ament_index_python",
}
_MODULE_CLASS = re.compile(r"([A-Za-z_]\w*)(?:\.\w+)*:[A-Za-z_]\w*")


def _is_ros_module(module: str) -> bool:
    return module in ROS_MODULES or module.endswith("_msgs") or module.endswith("_interfaces")


def _manifest(folder: str) -> Package:
    path = ROOT / folder / "package.xml"
    assert path.is_file(), f"{folder}/ has no package.xml"
    return parse_package(str(path))


def _dependency_names(pkg: Package) -> set[str]:
    deps = (
        pkg.build_depends + pkg.buildtool_depends + pkg.build_export_depends
        + pkg.exec_depends + pkg.test_depends
    )
    return {d.name for d in deps}


def _sources(folder: str) -> list[Path]:
    """The package's modules, without its colcon ``setup.py``."""
    setup_py = ROOT / folder / "setup.py"
    return [p for p in sorted((ROOT / folder).rglob("*.py")) if p != setup_py]


def _imports(folder: str) -> dict[str, set[str]]:
    """Top-level module -> files of ``folder`` that import it (absolute imports only).

    A string constant of the form ``pkg.module:Class`` (how the registry and plans name node
    classes, loaded at run time) counts as an import of ``pkg`` when ``pkg`` is a sibling.
    """
    found: dict[str, set[str]] = {}
    for path in _sources(folder):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        rel = str(path.relative_to(ROOT))
        for node in ast.walk(tree):
            modules: list[str] = []
            if isinstance(node, ast.Import):
                modules = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules = [node.module]
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                match = _MODULE_CLASS.fullmatch(node.value)
                if match and match.group(1) in INTERNAL:
                    modules = [match.group(1)]
            for module in modules:
                found.setdefault(module.split(".")[0], set()).add(rel)
    return found


def _project_table() -> dict[str, object] | None:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        try:
            import tomli as tomllib
        except ImportError:
            return None
    with (ROOT / "pyproject.toml").open("rb") as f:
        data: dict[str, object] = tomllib.load(f)
    return data


def _setup_cfg(folder: str) -> configparser.ConfigParser:
    """The folder's ``setup.cfg`` (read as setuptools does, without interpolation)."""
    cfg = configparser.ConfigParser(interpolation=None)
    path = ROOT / folder / "setup.cfg"
    assert cfg.read(path, encoding="utf-8"), f"{folder}/setup.cfg is missing"
    return cfg


def _cfg_list(value: str) -> list[str]:
    """A setup.cfg list value (one entry a line), stripped, without blank lines."""
    return [line.strip() for line in value.splitlines() if line.strip()]


ALL_FOLDERS = [*PYTHON_PACKAGES, *INTERFACE_PACKAGES]


def test_python_package_list_matches_pyproject() -> None:
    data = _project_table()
    if data is None:
        pytest.skip("no TOML reader (tomllib or tomli)")
    tool = data["tool"]
    assert isinstance(tool, dict)
    assert sorted(tool["setuptools"]["packages"]) == sorted(PYTHON_PACKAGES), (
        "pyproject.toml [tool.setuptools] packages and PYTHON_PACKAGES here differ: a new "
        "package folder needs a package.xml, setup.py, setup.cfg and resource marker too"
    )


@pytest.mark.parametrize("folder", ALL_FOLDERS)
def test_manifest_parses_with_the_folder_name(folder: str) -> None:
    pkg = _manifest(folder)
    expected = INTERFACE_PACKAGES.get(folder, folder)
    assert pkg.name == expected, f"{folder}/package.xml names {pkg.name!r}, not {expected!r}"
    assert pkg.package_format == 3
    pkg.validate()
    build_type = pkg.get_build_type()
    assert build_type == ("ament_cmake" if folder in INTERFACE_PACKAGES else "ament_python")


@pytest.mark.parametrize("folder", ALL_FOLDERS)
def test_internal_dependencies_exist(folder: str) -> None:
    pkg = _manifest(folder)
    for dep in sorted(_dependency_names(pkg)):
        if dep in INTERNAL or dep.startswith("omni_"):
            assert dep in REPO_PACKAGES, f"{folder}/package.xml depends on unknown {dep!r}"
            assert (ROOT / REPO_PACKAGES[dep] / "package.xml").is_file(), dep
        assert dep != pkg.name, f"{folder}/package.xml depends on itself"


@pytest.mark.parametrize("folder", PYTHON_PACKAGES)
def test_imports_are_declared(folder: str) -> None:
    declared = {d.name for d in _manifest(folder).exec_depends}
    missing = []
    for module, files in sorted(_imports(folder).items()):
        if module == folder:
            continue
        if module in INTERNAL or _is_ros_module(module):
            key = module
        elif module in PYTHON_KEYS:
            key = PYTHON_KEYS[module]
        else:
            continue  # the standard library, or a library this test does not know
        if key not in declared:
            missing.append(f"<exec_depend>{key}</exec_depend> (imported by {sorted(files)[0]})")
    assert not missing, f"{folder}/package.xml lacks: " + "; ".join(missing)


@pytest.mark.parametrize("folder", PYTHON_PACKAGES)
def test_colcon_build_files(folder: str) -> None:
    base = ROOT / folder
    marker = base / "resource" / folder
    assert marker.is_file(), f"{folder}/resource/{folder} (ament index marker) is missing"
    assert (base / "setup.py").is_file(), f"{folder}/setup.py is missing"
    cfg = _setup_cfg(folder)
    assert cfg["metadata"]["name"] == folder
    assert _cfg_list(cfg["options"]["package_dir"]) == [f"{folder} = ."]
    assert _cfg_list(cfg["options"]["packages"]) == [folder]
    assert cfg["develop"]["script_dir"] == f"$base/lib/{folder}"
    assert cfg["install"]["install_scripts"] == f"$base/lib/{folder}"


def test_console_scripts_live_in_their_packages() -> None:
    data = _project_table()
    if data is None:
        pytest.skip("no TOML reader (tomllib or tomli)")
    project = data["project"]
    assert isinstance(project, dict)
    for script, target in project.get("scripts", {}).items():
        owner = target.split(".")[0].split(":")[0]
        assert owner in PYTHON_PACKAGES, f"script {script} -> {target}: unknown package"
        cfg = _setup_cfg(owner)
        lines = _cfg_list(cfg.get("options.entry_points", "console_scripts", fallback=""))
        scripts = {}
        for line in lines:
            name, _, value = line.partition("=")
            scripts[name.strip()] = value.strip()
        assert scripts.get(script) == target, f"{owner}/setup.cfg lacks script {script}"


def test_root_is_not_a_colcon_package() -> None:
    """A package at the root would stop colcon from looking into the package folders."""
    for name in ("package.xml", "setup.py", "setup.cfg", "colcon.pkg", "COLCON_IGNORE",
                 "AMENT_IGNORE", "CATKIN_IGNORE"):
        assert not (ROOT / name).exists(), f"{name} at the repository root hides the packages"
