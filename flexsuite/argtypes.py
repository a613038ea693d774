"""argparse ``type=`` helpers shared by the command-line tools: integers checked against a range, flexibility
levels, so a bad value is one ``prog: error: argument --x: ...`` line (exit 2) before any work starts; and the
one flag for levels, ``--flex`` (`add_flex`), whose old name ``--levels`` is refused naming it."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from flexsuite.levels import parse_levels
from flexsuite.seeding import MAX_SEED


def bounded_int(minimum: int, maximum: int | None = None, why: str = "") -> Callable[[str], int]:
    """An argparse type: an integer in [minimum, maximum] (no upper bound when maximum is None).

    ``why`` (e.g. "2 * nreps + 1 grids") is appended to the error message.
    """
    valid = f"an integer >= {minimum}" if maximum is None else f"an integer in [{minimum}, {maximum}]"
    valid += f" ({why})" if why else ""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {valid}; got {text!r}") from None
        if value < minimum or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"must be {valid}; got {value}")
        return value

    parse.__name__ = "integer"  # argparse names the type in its own messages
    return parse


def seed(maximum: int = MAX_SEED, why: str = "") -> Callable[[str], int]:
    """An argparse type for a random seed: an integer in [0, maximum] (at most numpy's RandomState range)."""
    return bounded_int(0, maximum, "; ".join(filter(None, ["a numpy RandomState seed", why])))


def levels(text: str) -> tuple[int, ...]:
    """An argparse type: flexibility levels as one word of integers and inclusive ranges separated by commas
    (``--flex 0-8``, ``--flex 0,4,8``, ``--flex 0,2-4``), in the order given (`flexsuite.levels.parse_levels`:
    each level 0..8 at most once)."""
    try:
        return parse_levels(text.replace(",", " ").split())
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


levels.__name__ = "levels"


FLEX_SYNTAX = "--flex 0-8, --flex 0,4,8"


class RefusedLevels(argparse.Action):
    """A hidden ``--levels``: the toolkit names levels ``--flex``, in `levels`' syntax, so ``--levels`` is one
    error line naming ``--flex`` (exit 2) instead of a silent second vocabulary."""

    def __call__(self, parser, namespace, values, option_string=None):
        parser.error(f"argument {option_string}: {parser.prog} takes the levels as --flex, in flexsuite-train's "
                     f"syntax: {FLEX_SYNTAX}")


def add_flex(parser: argparse.ArgumentParser, help: str, default: tuple[int, ...] | None = None) -> None:
    """Adds ``--flex LEVELS`` (type `levels`: a tuple of levels 0..8, `default` when absent) and the refused
    ``--levels`` (`RefusedLevels`) to `parser`."""
    parser.add_argument("--flex", type=levels, default=default, metavar="LEVELS", help=help)
    parser.add_argument("--levels", nargs="*", action=RefusedLevels, help=argparse.SUPPRESS)
