"""Griffe extension: the constructor signature of a declared ``Plant`` / ``Controller`` subclass.

A declaration becomes a frozen, keyword-only dataclass when its class is made
(``Declared.__init_subclass__``), so its ``__init__`` exists only at run time and static analysis
sees a class without parameters; its numpydoc ``Parameters`` section would then name parameters
that "do not appear in the signature".  This extension gives every class that names ``Plant``
or ``Controller`` as a base the ``__init__(self, *, name=default, ...)`` that the dataclass will have: one keyword-only
parameter per ``Param(default, ...)`` class attribute, in declaration order.
"""

from __future__ import annotations

from typing import Any

import griffe

#: Base classes whose subclasses are declarations.
DECLARED_BASES = {"Plant", "Controller"}


def _is_param(value: Any) -> bool:
    return isinstance(value, griffe.ExprCall) and str(value.function).split(".")[-1] == "Param"


def _default(call: griffe.ExprCall) -> str | None:
    positional = [a for a in call.arguments if not isinstance(a, griffe.ExprKeyword)]
    if positional:
        return str(positional[0])
    return next((str(a.value) for a in call.arguments if isinstance(a, griffe.ExprKeyword) and a.name == "default"),
                None)


class DeclaredSignatures(griffe.Extension):
    """Add the dataclass ``__init__`` of declared classes (see the module docstring)."""

    def on_class_members(self, *, node: Any, cls: griffe.Class, agent: Any, **kwargs: Any) -> None:
        """Give ``cls`` its keyword-only constructor when it derives from a declared base."""
        if cls.name in DECLARED_BASES or "__init__" in cls.members:
            return
        if not any(str(b).split(".")[-1] in DECLARED_BASES for b in cls.bases):
            return
        params = [griffe.Parameter("self", kind=griffe.ParameterKind.positional_or_keyword)]
        for name, member in cls.members.items():
            if getattr(member, "is_attribute", False) and _is_param(member.value):
                params.append(griffe.Parameter(name, kind=griffe.ParameterKind.keyword_only,
                                               default=_default(member.value)))
        init = griffe.Function("__init__", parameters=griffe.Parameters(*params), parent=cls,
                               lineno=cls.lineno, endlineno=cls.lineno)
        cls.set_member("__init__", init)
