"""The command's import of pyvista's plotting holds Ctrl-C off until it is done (perlin_warp.cli.pyvista_loading).

A KeyboardInterrupt raised inside one of VTK's extension module imports left
it half made, and the preview died of a segmentation fault (exit 139). Here
a stand-in ``pyvista.plotting`` sends itself SIGINT halfway through its
import: the import must finish, and the interrupt come right after it.
"""

import importlib.abc
import importlib.machinery
import os
import signal
import sys
import time
import types

import pytest

from perlin_warp.cli.errors import CliError
from perlin_warp.cli.pyvista_loading import load_pyvista


class _StandIn(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds ``pyvista`` and ``pyvista.plotting``; the latter interrupts its own import (or fails it)."""

    def __init__(self, missing=False):
        self.missing, self.finished = missing, False

    def find_spec(self, name, path=None, target=None):
        if name in ("pyvista", "pyvista.plotting"):
            if self.missing:
                raise ModuleNotFoundError(f"No module named {name!r}")
            return importlib.machinery.ModuleSpec(name, self, is_package=name == "pyvista")
        return None

    def create_module(self, spec):
        return types.ModuleType(spec.name)

    def exec_module(self, module):
        if module.__name__ == "pyvista.plotting":
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # (a KeyboardInterrupt would land here, inside the import)
            self.finished = True


@pytest.fixture
def stand_in(monkeypatch):
    def install(**kwargs):
        finder = _StandIn(**kwargs)
        for name in ("pyvista", "pyvista.plotting"):
            monkeypatch.delitem(sys.modules, name, raising=False)
        monkeypatch.setattr(sys, "meta_path", [finder] + sys.meta_path)
        return finder
    return install


def test_a_ctrl_c_during_the_import_comes_once_it_is_done(stand_in):
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finder = stand_in()
    with pytest.raises(KeyboardInterrupt):
        load_pyvista()
    assert finder.finished
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # (restored)


def test_a_missing_pyvista_is_one_error_naming_the_fix(stand_in):
    stand_in(missing=True)
    with pytest.raises(CliError, match="the preview needs pyvista: pip install pyvista"):
        load_pyvista()
