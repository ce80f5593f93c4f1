"""One memo for values built from a sequence of obstacle arrays (edge sets, indices, keys).

Obstacle parts are numpy arrays, which do not hash by value, and the tuples that hold
them cannot be weakly referenced; the env hands every view of one world the same tuple
of the same arrays. ``PartsMemo`` keys a value on the identity of the elements (the
``id`` of each array) and keeps the sequence alive while the value is cached, so an id
can never be reused for another array under a live entry. Bounded (least recently used
first out). Used by ``pursuit_env.view`` and by the controllers (``agents.partindex``,
``agents.navigation``).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Sequence
from typing import Generic, TypeVar

T = TypeVar("T")


class PartsMemo(Generic[T]):
    """``memo(parts)``: ``build(parts)``, built once per sequence of the same array objects.

    Args:
        build: makes the value from the parts (called on a miss only).
        maxsize: entries kept (least recently used dropped first).
    """

    def __init__(self, build: Callable[[Sequence], T], maxsize: int = 64) -> None:
        """See the class docstring."""
        if maxsize < 1:
            raise ValueError(f"maxsize must be >= 1, got {maxsize!r}")
        self._build = build
        self._maxsize = maxsize
        self._entries: OrderedDict[tuple[int, ...], tuple[tuple, T]] = OrderedDict()
        self._last: tuple[Sequence, T] | None = None  # the common case: the same object again

    def __call__(self, parts: Sequence) -> T:
        """The value for ``parts`` (a sequence of arrays)."""
        last = self._last
        if last is not None and last[0] is parts:
            return last[1]
        key = tuple(map(id, parts))
        hit = self._entries.get(key)
        if hit is None:
            held = tuple(parts)  # keeps every keyed array alive: its id stays its own
            hit = (held, self._build(parts))
            self._entries[key] = hit
            if len(self._entries) > self._maxsize:
                self._entries.popitem(last=False)
        else:
            self._entries.move_to_end(key)
        self._last = (parts, hit[1])
        return hit[1]

    def __len__(self) -> int:
        """The number of cached values."""
        return len(self._entries)

    def clear(self) -> None:
        """Drop every cached value."""
        self._entries.clear()
        self._last = None
