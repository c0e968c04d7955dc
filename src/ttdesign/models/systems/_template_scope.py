"""The module a Drake template is defined in, found without ``inspect.stack()``.

pydrake's template containers (``TemplateSystem``, and the ``ToScalarType`` methods it adds
to every instantiation) find their defining module as ``inspect.getmodule(inspect.stack()[2][0])``
when no scope is given. ``inspect.stack()`` reads the source line and resolves the module of
*every* frame on the stack, each a scan of ``sys.modules``: at import time, under a dozen nested
imports, 18 such calls were 0.6 s of the 1.6 s it took to import the rate analysis (measured
on the 2-core machine, docs/measurements.md). The frame wanted is ``sys._getframe(2)``; its
module is the same, and only that one frame is resolved.

:func:`install` puts the lookup in place of pydrake's (both modules that bind it); it leaves
pydrake alone if its private helper is not there (another Drake), where only the speed is lost.
"""

from __future__ import annotations

import inspect
import sys
import types

import pydrake.common.cpp_template as cpp_template
import pydrake.systems.scalar_conversion as scalar_conversion

__all__ = ["install", "module_from_stack"]


def module_from_stack(frame: int = 2) -> types.ModuleType | None:
    """The module of the frame ``frame`` levels above this call (pydrake's
    ``_get_module_from_stack`` contract: 2 is the caller's caller).

    Parameters
    ----------
    frame : int
        Levels above this function's own frame (0).

    Returns
    -------
    types.ModuleType | None
        That frame's module (None where ``inspect`` finds none).
    """
    return inspect.getmodule(sys._getframe(frame))


def install() -> bool:
    """Use :func:`module_from_stack` for pydrake's template scopes.

    Returns
    -------
    bool
        Whether pydrake had the helper (and it was replaced).
    """
    done = False
    for module in (cpp_template, scalar_conversion):
        if callable(getattr(module, "_get_module_from_stack", None)):
            module._get_module_from_stack = module_from_stack
            done = True
    return done
