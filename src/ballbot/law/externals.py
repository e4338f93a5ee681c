"""Functions a law calls but does not define: supplied per definition (a robot's model).

Lotfiani's controller evaluates its internal model (the mass matrix, forcing and drive Jacobian
of a nominal copy of the robot), whose code is generated per model structure
(:mod:`ballbot.models.codegen`). The law module declares such a function with :func:`extern`;
its :class:`~ballbot.law.definition.LawDefinition` names the generated function that stands for
it (:class:`External`), and every target uses that one: the Python target calls it, the
compiled loop and the C library print it with the law.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import Any


class Extern:
    """A declared function of a law, bound by its definition (calling it unbound fails)."""

    def __init__(self, name: str, doc: str) -> None:
        self.__name__ = name
        self.__doc__ = doc

    def __call__(self, *args: Any) -> Any:
        raise RuntimeError(f"law function {self.__name__} is supplied by the law's definition: "
                           "run the law through LawDefinition.instance(), not by calling the "
                           "module's function directly")

    def __repr__(self) -> str:
        return f"extern({self.__name__!r})"


def extern(name: str, doc: str = "") -> Extern:
    """Declare a function the law's definition supplies (see the module docstring)."""
    return Extern(name, doc)


@dataclass(frozen=True)
class External:
    """What stands for a declared function: ``module.function``.

    Attributes
    ----------
    name : str
        The name the law calls (declared with :func:`extern`).
    module : module
        The module holding the function (a generated model module, in the law subset).
    function : str
        Its name there.
    """

    name: str
    module: ModuleType
    function: str
