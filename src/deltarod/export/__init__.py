"""Models as dependency-free C for a real controller (``deltarod export``; docs/export.md).

:func:`generate` writes the paper's model (any switches), the traditional model (eq. 39) or the exact model (a
closed form derived symbolically) for one parameter set as C99 source (:class:`Export`: ``<name>.c``, ``<name>.h``,
README), :func:`write` puts it in an output folder, and :func:`build` compiles and loads it
(:class:`Compiled`) to call it from Python. Modules: :mod:`~deltarod.export.ccode` (the C every model shares),
:mod:`~deltarod.export.paper`, :mod:`~deltarod.export.exact`, :mod:`~deltarod.export.source`,
:mod:`~deltarod.export.compiled`.
"""

from ..core.cbuild import compile_library, compiler
from .ccode import ERRORS, ErrorCode
from .compiled import EQUAL, Compiled, Difference, build, compare, difference, python_torques
from .source import MODELS, STRICT_FLAGS, Export, default_name, generate, write

__all__ = [
    "EQUAL",
    "ERRORS",
    "MODELS",
    "STRICT_FLAGS",
    "Compiled",
    "Difference",
    "ErrorCode",
    "Export",
    "build",
    "compare",
    "compile_library",
    "compiler",
    "default_name",
    "difference",
    "generate",
    "python_torques",
    "write",
]
