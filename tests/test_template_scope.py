"""pydrake's template scopes found from one frame (:mod:`ttdesign.models.systems._template_scope`):
the same module ``inspect.stack()`` gives, and in place for every system's template."""

from __future__ import annotations

import copy
import inspect

import pydrake.common.cpp_template as cpp_template
import pydrake.systems.scalar_conversion as scalar_conversion
from pydrake.autodiffutils import AutoDiffXd

import ttdesign.models.systems.inductosyn as inductosyn_module
from ttdesign.models.systems._template_scope import module_from_stack


class _Probe:
    """Asks, from inside ``copy.deepcopy`` (a pure-Python caller in another module), for the
    module of its caller both ways."""

    def __deepcopy__(self, memo):
        # pydrake's lookup, as its helper does it: stack()[0] is this frame, [1] the caller.
        return module_from_stack(2), inspect.getmodule(inspect.stack()[1][0])


def test_the_frame_is_the_one_inspect_stack_gives():
    fast, slow = copy.deepcopy(_Probe())
    assert fast is slow is copy


def test_pydrake_uses_it_and_the_templates_keep_their_modules():
    """Installed on import of the systems (a Drake without the helper would fail here: only the
    start-up time is lost then, and this says so), and the scopes are those pydrake's own
    lookup gives: a system's template its module, the scalar-conversion methods pydrake's."""
    assert cpp_template._get_module_from_stack is module_from_stack
    assert scalar_conversion._get_module_from_stack is module_from_stack
    assert inductosyn_module.Inductosyn_.get_module_name() == "ttdesign.models.systems.inductosyn"
    method = inductosyn_module.Inductosyn_[AutoDiffXd].ToScalarType
    assert method._scope is scalar_conversion
