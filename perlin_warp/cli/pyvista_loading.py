"""pyvista and VTK's rendering libraries imported for the preview, with Ctrl-C held off until they are in.

A KeyboardInterrupt raised inside the import of one of VTK's extension
modules (their import runs Python code between C initialisations) left it
half made, and the process then died of a segmentation fault, exit 139,
with no message: 7 of about 80 Ctrl-Cs sent 1.3-1.9 s into a preview on the
2-core machine. The imports take about 0.5 s; a Ctrl-C or SIGTERM meanwhile
is raised as soon as they are done (exit 130 / 143, "interrupted").
"""

from __future__ import annotations

from .errors import CliError


def load_pyvista() -> None:
    """Import pyvista and ``pyvista.plotting`` (VTK's rendering); CliError naming the fix when pyvista is missing."""
    from .._batch_signals import signals_held

    with signals_held():
        try:
            import pyvista.plotting  # noqa: F401  (what pyvista.Plotter would import on first use)
        except ImportError:
            missing = True
        else:
            missing = False
    if missing:  # (raised after the block: a signal held meanwhile is raised first, not lost)
        raise CliError("the preview needs pyvista: pip install pyvista")
