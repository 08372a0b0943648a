"""The ``terramech`` command line: the parser, and one-line errors.

Every user error prints one line, ``terramech: error: ...``, naming the
input (by the flag that sets it: each command declares which flag sets
which input, so the library's :class:`~terramech.errors.InputError` is
relabelled, never parsed), the allowed range and the value received, and
exits with status 2. An output that cannot be written (``OSError``: a full
disk, a folder made read-only mid-run) is one line naming the path, status
2; Ctrl+C is one line, status 130, with the checkpoints kept.
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
from collections.abc import Callable, Sequence

from terramech.cli import render, runs, testbed, validate, wheel
from terramech.errors import InputError
from terramech.folders import oserror_text

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``terramech``."""
    parser = argparse.ArgumentParser(
        prog="terramech",
        description="Traction of off-road vehicles on deformable soil (Bekker, "
        "Janosi-Hanamoto; Li & Sandu 2007). All inputs and outputs in SI units.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    wheel.register(sub)
    testbed.register(sub)
    validate.register(sub)
    runs.register(sub)
    render.register(sub)
    runs.register_demo(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status.

    Called as the command itself (``argv`` None: ``terramech ...`` or
    ``python -m terramech``, whose process ends right after), it freezes the
    objects made for the garbage collector (``gc.freeze``) before it
    returns, so the interpreter's exit does not walk them all again: 0.35 s
    of a short ``terramech run``'s 1.1 s (numba's and matplotlib's objects).
    Files are closed and written before that; exit handlers still run.
    """
    status = _main(argv)
    if argv is None:
        gc.freeze()
    return status


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except InputError as error:  # user input: one line, no traceback
        flag = getattr(args, "flags", {}).get(error.parameter)
        print(
            f"terramech: error: {error.named(flag) if flag else error}", file=sys.stderr
        )
        return 2
    except ValueError as error:  # numpy, xarray or a library: still one line
        print(f"terramech: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:  # a file that cannot be written (a full disk) or read
        print(f"terramech: error: {oserror_text(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        out = getattr(args, "out", None)
        kept = (
            f"; finished chunks of a study stay in {os.path.join(out, 'checkpoints')} "
            "and the same command resumes from them"
            if out
            else ""
        )
        print(f"terramech: interrupted{kept}", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `terramech scenarios --keys | head`: not an error
        # Python flushes stdout again at exit; point it at /dev/null first.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
