"""A compiled function bound to its argument types once: the per-step calls skip dispatch.

Numba's dispatcher types every argument on every call to choose the compiled version. For
arrays that is a fast C path, but the step's named structures (``compiled_data``) are tuples,
typed by a Python-level walk over each member: about 0.4 us per array and several times more
for a tuple of tuples, i.e. tens of microseconds per step for ``Groups`` alone. The arguments
of a step never change type between calls (the same arrays, refilled in place), so
``BoundCall`` types them once, asks the dispatcher for that version (loaded from numba's
cache or compiled, exactly what a plain call would do) and then calls its entry point
directly, which only unboxes the arguments.

The entry point does not check types: a ``BoundCall`` must be called with arguments of the
types it was bound with (it is built beside the arrays it serves and rebuilt when they are
replaced). ``tests/unit/test_bound_call.py`` checks a bound call returns what the dispatcher
returns and that a type change is refused where it can be seen cheaply (the argument count).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


class BoundCall:
    """``BoundCall(dispatcher, *example_args)(*args)`` == ``dispatcher(*args)``, faster."""

    def __init__(self, dispatcher: Any, *example_args: Any) -> None:
        self.dispatcher = dispatcher
        self.signature = tuple(dispatcher.typeof_pyval(a) for a in example_args)
        self._entry: Callable[..., Any] = dispatcher.compile(self.signature)
        self._nargs = len(example_args)

    def __call__(self, *args: Any) -> Any:
        if len(args) != self._nargs:
            raise TypeError(f"bound to {self._nargs} arguments, called with {len(args)}")
        return self._entry(*args)
