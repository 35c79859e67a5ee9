"""Slotted records of a step's constants, and the named tuples the compiled loop takes.

The control laws (:mod:`roofbolter_control.laws`, :func:`roofbolter_control.observers.
observer_step`) read their constants as attributes: in Python from a slotted record (the
fastest attribute read), in the study engine's compiled loop from the named tuple of the same
fields (what numba compiles).
"""

from typing import Any
from typing import Tuple


class Constants:
    """
    Constants of a step as a slotted record: what the scalar code reads (fast attributes).

    A subclass names its fields in ``__slots__`` and its named tuple in ``tuple_type``;
    :meth:`as_tuple` gives that named tuple, what the compiled loop takes (same field names,
    so the same functions read either).
    """

    __slots__: Tuple[str, ...] = ()
    tuple_type: Any = None

    def __init__(self, **values: Any) -> None:
        for name in self.__slots__:
            setattr(self, name, values[name])

    def as_tuple(self) -> Any:
        """Return the constants as the named tuple :attr:`tuple_type`."""
        return self.tuple_type(*(getattr(self, name) for name in self.__slots__))
