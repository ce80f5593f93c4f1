"""Checks of single values that every entry point shares: counts, seeds, options, actions.

Each check returns the value in its plain form or raises ValueError naming the field and
the value. The command-line tools use them through argparse (``flag``), so a bad flag is
one line on stderr and exit code 2 before anything is written.
"""

from __future__ import annotations

import argparse
import os
import warnings
from collections.abc import Callable, Collection, Mapping, Sequence
from typing import Any, NoReturn

import numpy as np


def _is_int(value: Any) -> bool:
    """Whether ``value`` is a Python or numpy integer (not a bool)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def check_int(value: Any, name: str, lo: int, hi: int | None = None) -> int:
    """``value`` as a plain int in ``[lo, hi]``; ValueError naming ``name`` otherwise.

    Bools, floats (even ``3.0``) and strings are refused: a count is an integer.

    Args:
        value: The value to check.
        name: How the message names it (a keyword, or a flag such as ``--workers``).
        lo: Smallest value accepted.
        hi: Largest value accepted (None: no upper bound).
    """
    if not _is_int(value) or value < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")
    if hi is not None and value > hi:
        raise ValueError(f"{name} must be an integer <= {hi}, got {value!r}")
    return int(value)


def check_seed(seed: Any, name: str = "seed") -> int | None:
    """A seed: None (fresh entropy) or an int >= 0, returned as a plain int.

    Raises:
        ValueError: ``"seed must be an int >= 0, got ..."`` for a negative int, a bool, a
            float (``1.5`` or ``1.0``), a string (``"7"``) or anything else.
    """
    if seed is None:
        return None
    if not _is_int(seed) or seed < 0:
        raise ValueError(f"{name} must be an int >= 0, got {seed!r} ({type(seed).__name__})")
    return int(seed)


def check_options(
    options: Any, valid: Collection[str], name: str = "options", unknown_keys: str = "raise"
) -> dict[str, Any]:
    """``options`` (None or a mapping with only keys of ``valid``) as a new dict.

    ``unknown_keys``: ``"raise"`` refuses a key not in ``valid``; ``"warn"`` warns
    (``UserWarning``, naming it and the valid keys) and keeps only the valid ones: what
    an env's ``reset`` does, as PettingZoo's own API tests pass ``{"options": 1}``.

    Raises:
        ValueError: ``options`` is not a mapping, or (``"raise"``) has a key not in
            ``valid``; the message names the unknown keys and lists the valid ones.
    """
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(
            f"{name} must be a dict (valid keys: {sorted(valid)}), got {type(options).__name__}"
        )
    unknown = sorted(repr(k) for k in options if not (isinstance(k, str) and k in valid))
    if unknown:
        msg = f"{name} has unknown key(s) {', '.join(unknown)}; valid keys: {sorted(valid)}"
        if unknown_keys != "warn":
            raise ValueError(msg)
        warnings.warn(msg + " (ignored)", UserWarning, stacklevel=3)
        return {k: v for k, v in options.items() if isinstance(k, str) and k in valid}
    return dict(options)


def check_action_array(actions: Any, shape: Sequence[int], name: str = "actions") -> np.ndarray:
    """``actions`` as an ndarray of real numbers of exactly ``shape``, all finite.

    Integer and floating dtypes are accepted and returned as they are (no copy when
    ``actions`` is already such an array). Boolean, complex, string and object arrays are
    refused (a complex action would lose its imaginary part, a boolean one is no
    command), and so are NaN, inf and any other shape.

    Args:
        actions: The actions, e.g. ``(num_envs, n_agents, 2)`` commands (unitless, on
            the unit disk).
        shape: The shape required.
        name: How the message names the argument.

    Raises:
        ValueError: naming ``name``, the dtype, the shape or the first non-finite entry.
    """
    want = tuple(int(s) for s in shape)
    try:
        a = np.asarray(actions)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"{name} must be an array of real numbers, got {exc}") from None
    if a.dtype.kind not in "iuf":
        raise ValueError(
            f"{name} must hold real numbers (an integer or float dtype), got dtype {a.dtype} "
            "(boolean, complex, string and object arrays are refused)"
        )
    if a.shape != want:
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    if a.dtype.kind == "f":
        bad = ~np.isfinite(a)
        if bad.any():
            where = tuple(int(i) for i in np.argwhere(bad)[0])
            raise ValueError(f"{name}{list(where)} must be finite, got {a[where]!r}")
    return a


def physical_memory() -> int | None:
    """This machine's physical memory [bytes], or None where the OS does not say."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


def check_fits_memory(count: Any, name: str, bytes_each: float, budget: int | None = None) -> int:
    """``count`` (an int >= 1) whose estimated memory ``count * bytes_each`` fits ``budget``.

    For a count that sizes arrays before anything runs (``num_envs`` worlds): a count
    that cannot fit is refused before the allocation, not after memory has grown.

    Args:
        count: The count to check.
        name: How the message names it (``num_envs``).
        bytes_each: Estimated bytes per unit of ``count`` (> 0).
        budget: Bytes allowed; None: this machine's physical memory (no bound where the
            OS does not say).

    Raises:
        ValueError: naming ``name``, the estimate in GiB, the budget and the largest
            count that fits.
    """
    n = check_int(count, name, 1)
    if not bytes_each > 0:
        raise ValueError(f"bytes_each must be > 0 bytes, got {bytes_each!r}")
    limit = physical_memory() if budget is None else int(budget)
    if limit is None or n * bytes_each <= limit:
        return n
    raise ValueError(
        f"{name}={n} needs ~{n * bytes_each / 2**30:.3g} GiB ({bytes_each:.3g} bytes each), "
        f"more than the {limit / 2**30:.3g} GiB "
        f"{'of physical memory' if budget is None else 'allowed'}; the largest {name} that "
        f"fits is {int(limit // bytes_each)}"
    )


def check_names(names: Sequence[str], name: str, valid: Collection[str] | None = None) -> list[str]:
    """A non-empty list of distinct names (``valid``: each one of them).

    A name given twice is refused, not dropped: a grid that lists a method twice would
    run its trials twice.

    Raises:
        ValueError: naming ``name`` when the list is empty, repeats a name or (with
            ``valid``) holds an unknown one.
    """
    items = list(names)
    if not items:
        raise ValueError(f"{name} is empty; give at least one name")
    twice = sorted({x for x in items if items.count(x) > 1})
    if twice:
        raise ValueError(f"{name} lists {', '.join(map(repr, twice))} more than once")
    if valid is not None:
        bad = [x for x in items if x not in valid]
        if bad:
            raise ValueError(f"{name}: unknown {bad}; valid: {sorted(valid)}")
    return items


def flag(
    check: Callable[..., Any],
    name: str,
    parse: Callable[[str], Any] = int,
    what: str = "an integer",
    **kw: Any,
) -> Callable[[str], Any]:
    """An argparse ``type=`` function: ``parse`` the text, then ``check(value, name, **kw)``.

    A failure of either is an ``argparse.ArgumentTypeError`` with the check's message
    (``what`` names what ``parse`` reads, for text it cannot read), so argparse reports
    the flag and exits with code 2.

    Example: ``ap.add_argument("--workers", type=flag(check_int, "workers", lo=1))``.
    """

    def convert(text: str) -> Any:
        try:
            value = parse(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"{name} must be {what}, got {text!r}") from None
        try:
            return check(value, name, **kw)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = name
    return convert


class CliParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit code 2.

    ``prog: error: <message> (see --help)``: the usage text argparse would print first
    is left out, so a refusal is a single line a script can log or match.
    """

    def error(self, message: str) -> NoReturn:
        """Print ``message`` as one line on stderr and exit with code 2."""
        text = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {text} (see --help)\n")
