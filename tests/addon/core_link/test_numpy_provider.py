"""addon/core_link/numpy_provider.py (bpy-free): which numpy builds fit, and the folder that holds only the lent
numpy."""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

import numpy

from addon.core_link import numpy_provider


def _info(**change):
    info = {"dir": str(Path(numpy.__file__).parent), "version": numpy.__version__,
            "python": list(sys.version_info[:2]), "soabi": sysconfig.get_config_var("SOABI")}
    return {**info, **change}


def test_only_a_build_for_this_python_and_abi_fits():
    assert numpy_provider._compatible(_info()) is None
    assert "the core's Python is 3.12" in numpy_provider._compatible(_info(python=[3, 12]))
    assert "its ABI is cpython-311d" in numpy_provider._compatible(_info(soabi="cpython-311d"))


def test_the_folder_holds_only_numpy_and_is_made_once(tmp_path):
    folder = numpy_provider.numpy_folder(_info(), root=tmp_path)
    names = sorted(p.name for p in folder.iterdir())
    assert names[0] == "numpy" and set(names) <= {"numpy", "numpy.libs"}
    assert (folder / "numpy" / "__init__.py").is_file()
    assert numpy_provider.numpy_folder(_info(), root=tmp_path) == folder
    assert [p.name for p in tmp_path.iterdir()] == [folder.name]  # no staging folder left


def test_a_python_with_numpy_keeps_its_own():
    assert numpy_provider.ensure_numpy() == "own"
