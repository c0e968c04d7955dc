"""Drake systems, one per physical component of an axis servo (Fig. 4).

Each system is a ``TemplateSystem`` (double and AutoDiffXd) so that Drake's ``Linearize`` can
differentiate the Diagram, keeps its parameters in a frozen dataclass of its own (made from a
design by :mod:`ttdesign.models.params`; nothing here reads the design), names its ports for
the signal they carry, and states units (SI) in its docstring.
"""

from ttdesign.models.systems._template_scope import install as _install_template_scope

# Before any system here defines its template (why: the module's docstring).
_install_template_scope()
