"""A command's `main(argv)` called in this process as a subprocess would run it: its exit status (argparse's
`SystemExit` included), stdout and stderr, as a `subprocess.CompletedProcess`. The imports and jitted
functions of this process are reused; a command that must die at a chosen moment still needs a subprocess."""

from __future__ import annotations

import contextlib
import io
import subprocess
from collections.abc import Callable, Sequence


def in_process(main: Callable[[list[str]], int | None], argv: Sequence[str], program: str
               ) -> subprocess.CompletedProcess:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(argv))
        except SystemExit as e:  # argparse's errors and --help
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    return subprocess.CompletedProcess([program, *argv], 0 if code is None else code, out.getvalue(),
                                       err.getvalue())
