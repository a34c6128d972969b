"""The three packages are layered: ftx8_interfaces_py <- ftx8_control <- ftx8_sim <- scripts.

Every module's imports are read from its syntax tree (every ``import`` and ``from ... import``, at
module level or inside a function, relative ones resolved): a package may import only the packages
below it, so the controllers install and run without the simulator (docs/architecture.md).
scripts/ may import anything. A second test holds each package's package.xml and setup.py to
exactly what its modules import.
"""
from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "src"
#: layer of each package: a module may import a package of its own layer or a lower one
LAYERS = {"ftx8_interfaces_py": 0, "ftx8_control": 1, "ftx8_sim": 2}

#: import name -> package.xml key (rosdep) and setup.py requirement (None: from ROS, not pip)
THIRD_PARTY = {
    "numpy": ("python3-numpy", "numpy"),
    "scipy": ("python3-scipy", "scipy"),
    "numba": ("python3-numba", "numba"),
    "yaml": ("python3-yaml", "pyyaml"),
    "matplotlib": ("python3-matplotlib", "matplotlib"),
    "mcap": ("python3-mcap", "mcap"),
    "mcap_ros2": ("python3-mcap-ros2-support", "mcap-ros2-support"),
    # the bag reader's chunk decompression (ftx8_interfaces_py/bag/chunks.py), what mcap itself uses
    "zstandard": ("python3-zstandard", "zstandard"),
    "lz4": ("python3-lz4", "lz4"),
    "dask": ("python3-dask", "dask"),
    "distributed": ("python3-distributed", "distributed"),
    "pyarrow": ("python3-pyarrow", "pyarrow"),
    "tqdm": ("python3-tqdm", "tqdm"),   # the scripts' overall progress (ftx8_sim.progress)
    # the live view and the 3D scene (ftx8_sim.scene, nodes/foxglove_node.py); no rosdep key of its own
    "foxglove": ("python3-foxglove-sdk-pip", "foxglove-sdk"),
    # the second world (ftx8_sim/mujoco/): the PyPI wheel; no rosdep key of its own
    "mujoco": ("python3-mujoco-pip", "mujoco"),
}


def _module_name(path: Path, pkg_root: Path) -> str:
    rel = path.relative_to(pkg_root).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path, module: str) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``path`` (module ``module``; '' for a script)."""
    is_pkg = path.name == "__init__.py"
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.extend((node.lineno, a.name) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                out.append((node.lineno, node.module))
                continue
            base = module.split(".")
            base = base if is_pkg else base[:-1]
            base = base[:len(base) - (node.level - 1)]
            target = ".".join(base + ([node.module] if node.module else []))
            out.append((node.lineno, target))
    return out


def package_modules(pkg: str):
    """(path, module name) of every module of package ``pkg`` (src/<pkg>/<pkg>/)."""
    pkg_root = SRC / pkg
    for path in sorted((pkg_root / pkg).rglob("*.py")):
        yield path, _module_name(path, pkg_root)


def layer_violations() -> list[str]:
    bad = []
    for pkg, layer in LAYERS.items():
        for path, module in package_modules(pkg):
            for line, target in imports_of(path, module):
                top = target.split(".")[0]
                if LAYERS.get(top, -1) > layer:
                    bad.append(f"{path.relative_to(ROOT)}:{line}: {module} ({pkg}, layer {layer}) imports "
                               f"{target} ({top}, layer {LAYERS[top]})")
    return bad


def test_every_import_runs_down_the_layers():
    assert layer_violations() == []


def test_the_walker_sees_an_upward_import(tmp_path):
    """The check itself: a function-level and a relative import are resolved and caught."""
    pkg = tmp_path / "ftx8_control" / "ftx8_control"
    (pkg / "nodes").mkdir(parents=True)
    f = pkg / "nodes" / "x.py"
    f.write_text("def f():\n    from ftx8_sim.batch import setup\nfrom ..chain import Reference\n")
    got = sorted(imports_of(f, _module_name(f, tmp_path / "ftx8_control")))
    assert got == [(2, "ftx8_sim.batch"), (3, "ftx8_control.chain")]


def _third_party_imports(pkg: str) -> set[str]:
    names = set()
    for path, module in package_modules(pkg):
        for _line, target in imports_of(path, module):
            top = target.split(".")[0]
            if top != pkg and top not in sys.stdlib_module_names:
                names.add(top)
    return names


@pytest.mark.parametrize("pkg", sorted(LAYERS))
def test_package_declares_exactly_what_it_imports(pkg):
    """package.xml's exec_depend and setup.py's install_requires name every package the modules
    import (ROS packages in package.xml only, they come from ROS), and nothing else."""
    imported = _third_party_imports(pkg)
    unknown = {m for m in imported if m not in THIRD_PARTY and m not in LAYERS and not (
        m.startswith("rcl") or m.endswith("_msgs") or m.endswith("_interfaces") or m == "ament_index_python")}
    assert not unknown, f"add {sorted(unknown)} to THIRD_PARTY"
    want_xml = {THIRD_PARTY[m][0] if m in THIRD_PARTY else m for m in imported}
    xml = (SRC / pkg / "package.xml").read_text()
    got_xml = set(re.findall(r"<exec_depend>([^<]+)</exec_depend>", xml))
    assert got_xml == want_xml
    want_pip = {THIRD_PARTY[m][1] for m in imported if m in THIRD_PARTY} | (imported & set(LAYERS))
    setup_py = (SRC / pkg / "setup.py").read_text()
    got_pip = set(re.findall(r'"([^"]+)"', setup_py.split("install_requires=[", 1)[1].split("]", 1)[0]))
    assert got_pip == want_pip
