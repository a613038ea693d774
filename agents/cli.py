"""What the three commands (flexsuite-train, -eval, -record) share: one error style, and Config's flags.

Every error a command finds, in its arguments or later (a run directory it refuses, a file it cannot write),
is one line `prog: error: message` on stderr and exit status 2, with no traceback and nothing written: `main`
returns `run(prog, body)`, and an argument error of `Parser` is raised as a `UsageError` that `run` reports.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from collections.abc import Callable
from pathlib import Path

from agents.config import PRESETS, Config, field_kinds
from flexsuite import argtypes
from flexsuite.seeding import MAX_SEED

EXIT_ERROR = 2
# The largest seed np.random.RandomState (dm_control's task_kwargs random) accepts, plus one.
SEED_LIMIT = MAX_SEED + 1
# The most members (levels x seeds) one multi-seed run trains. Every member holds its own evaluation
# environments, networks and replay in the one process: 2.8 MiB (flex_reacher) to 4.5 MiB (flex_ant) per member
# before its replay fills (measured, 400-300 networks), so 1024 members take about 4.5 GiB before their replays;
# the experiments need at most 180 (9 levels x 20 seeds). `agents.multiseed` also estimates the memory with the
# replays and refuses a run the machine cannot hold.
MAX_MEMBERS = 1024


class UsageError(ValueError):
    """A command-line argument that cannot be used."""


class Parser(argparse.ArgumentParser):
    """argparse, raising UsageError for a bad argument (reported by `run`) instead of printing usage and
    exiting; --help still prints the help and exits 0."""

    def error(self, message: str):
        raise UsageError(message)


def fail(prog: str, message: str) -> int:
    """Print `prog: error: message` (one line) on stderr; the exit status of an error, 2."""
    print(f"{prog}: error: {' '.join(str(message).split())}", file=sys.stderr)
    return EXIT_ERROR


EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE: what a shell reports for a command whose reader went away


def run(prog: str, body: Callable[[], int]) -> int:
    """`body()`'s exit status, or `fail`'s for the ValueError (bad input, a refused run directory or
    checkpoint) or OSError (whatever the checks could not foresee) it raises. A reader of stdout that went away
    (``prog ... | head``) ends the command quietly, `EXIT_BROKEN_PIPE`, as a Unix tool's does, not as an error."""
    try:
        return body()
    except BrokenPipeError:
        # stdout is gone: point it at /dev/null so the interpreter's flush at exit does not raise again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except (ValueError, OSError) as e:
        return fail(prog, str(e))


# ---- argument checks ------------------------------------------------------------------------------------------

def check_new_file(path: Path | str, force: bool, what: str) -> None:
    """UsageError unless `what` can be written to the file `path`: not a directory, not an existing file
    (unless `force`), under a writable directory (missing folders are made when it is written). Creates
    nothing."""
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"cannot write {what} to {path}: it is a directory (give a file name)")
    if os.path.lexists(path) and not force:
        raise UsageError(f"cannot write {what} to {path}: the file exists (pass --force to overwrite it, or "
                         "choose another path)")
    probe = next(p for p in path.absolute().parents if os.path.lexists(p))
    if not probe.is_dir():
        raise UsageError(f"cannot write {what} to {path}: {probe} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise UsageError(f"cannot write {what} to {path}: {probe} is not writable")


def check_seed(seed: int, flag: str = "--seed") -> None:
    """UsageError unless `seed` is an environment seed (a numpy RandomState's, 0..2**32-1)."""
    if not 0 <= seed < SEED_LIMIT:
        raise UsageError(f"{flag} must be an integer in [0, {SEED_LIMIT - 1}], got {seed}")


def check_episodes(episodes: int, seed: int) -> None:
    """UsageError unless an evaluation of `episodes` episodes from environment seed `seed` is possible: at least
    one, and seed + episodes - 1 (the last episode's seed where each episode has its own, the several-level
    evaluation) within [0, SEED_LIMIT); the one-level evaluation takes the same bound."""
    if episodes <= 0:
        raise UsageError(f"--episodes must be positive, got {episodes}")
    check_seed(seed)
    if seed + episodes > SEED_LIMIT:
        raise UsageError(f"--seed + --episodes - 1 (the last episode's seed) must be at most {SEED_LIMIT - 1}: "
                         f"--episodes at most {SEED_LIMIT - seed} from --seed {seed}, got {episodes}")


def parse_seeds(text: str, limit: int = MAX_MEMBERS) -> tuple[int, ...]:
    """The seeds of `--seeds`: integers and inclusive ranges separated by commas or spaces ("0-19", "0,3,7",
    "0-2 5"), in the order given, in time linear in their number. UsageError for a word that is neither, an
    empty range, a seed outside [0, SEED_LIMIT), a seed given twice, or more than `limit` seeds (counted from
    the ranges' ends before any range is expanded, so "0-4294967295" is refused at once)."""
    words = text.replace(",", " ").split()
    if not words:
        raise UsageError("--seeds names no seeds; give integers or ranges, e.g. --seeds 0-19 or --seeds 0,3,7")
    spans, count = [], 0
    for word in words:
        low, sep, high = word.partition("-")
        if not (low.isdigit() and (not sep or high.isdigit())):
            raise UsageError(f"--seeds: cannot read {word!r}; give integers or ranges low-high, e.g. 0-19 or 0,3,7")
        span = range(int(low), int(high if sep else low) + 1)
        if not span:
            raise UsageError(f"--seeds: the range {word!r} is empty (its low end exceeds its high end)")
        check_seed(span[0], "--seeds")
        check_seed(span[-1], "--seeds")
        count += len(span)
        if count > limit:
            raise UsageError(f"--seeds names {count} seeds or more; a multi-seed run trains at most {limit} members "
                             "(levels x seeds) in one process: split the seeds over several runs")
        spans.append(span)
    found, seen = [], set()
    for span in spans:
        for seed in span:
            if seed in seen:
                raise UsageError(f"--seeds lists seed {seed} twice; each seed is one member of the run")
            seen.add(seed)
            found.append(seed)
    return tuple(found)


# ---- Config's fields as flags ----------------------------------------------------------------------------------

def config_fields() -> list[dataclasses.Field]:
    """The Config fields that are flags (all but `preset`, which is --preset)."""
    return [f for f in dataclasses.fields(Config) if f.name != "preset"]


def _converter(name: str):
    kind = field_kinds()[name]

    def parse(text: str):
        try:
            return kind.parse(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {kind.name}, got {text!r}") from None

    return parse


def _show(value) -> str:
    if isinstance(value, tuple):
        return ",".join(map(str, value))
    return "none" if value is None else str(value).lower() if isinstance(value, bool) else str(value)


def preset_values(name: str) -> str:
    """Each preset's value of field `name`: "(default: 64)", or "(paper: 0.001, modern: 0.005)" where they
    differ."""
    default = next(f.default for f in dataclasses.fields(Config) if f.name == name)
    values = {p: PRESETS[p].get(name, default) for p in PRESETS}
    if len(set(map(_show, values.values()))) == 1:
        return f"(default: {_show(default)})"
    return "(" + ", ".join(f"{p}: {_show(v)}" for p, v in values.items()) + ")"


def levels_arg(text: str) -> tuple[int, ...] | None:
    """``--flex``'s argument, the same in every command: one level or several, integers and inclusive ranges
    separated by commas (``4``, ``0-8``, ``0,4,8``, ``0,2-4``; `flexsuite.levels.parse_levels`), or ``none`` (a
    dm_control task, which has no level)."""
    if text.strip().lower() == "none":
        return None
    return argtypes.levels(text)


def add_config_flags(parser: argparse.ArgumentParser, types: dict[str, tuple[Callable, str]] | None = None) -> None:
    """A `--field-name` flag per Config field (default None: not given), its help naming the presets' values;
    `types` {field: (parse, help)} replaces a field's parser and help (flexsuite-train's --flex takes levels)."""
    for f in config_fields():
        parse, own_help = (types or {}).get(f.name, (_converter(f.name), f.metadata["help"]))
        help_ = " ".join(x for x in (own_help, preset_values(f.name)) if x)
        nargs = field_kinds()[f.name].nargs
        extra = {} if nargs is None else {"nargs": nargs, "action": _TupleAction,
                                          "metavar": tuple("AB"[:nargs]) if nargs == 2 else f.name.upper()}
        parser.add_argument("--" + f.name.replace("_", "-"), dest=f.name, type=parse, default=None,
                            **{"metavar": f.name.upper(), **extra}, help=help_)


class _TupleAction(argparse.Action):
    """Store a flag of several words (``--flex-range 1 8``) as a tuple, as the Config field holds it."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, tuple(values))


def given_fields(args: argparse.Namespace) -> dict:
    """{field: value} of the Config flags given on the command line."""
    return {f.name: getattr(args, f.name) for f in config_fields() if getattr(args, f.name) is not None}
