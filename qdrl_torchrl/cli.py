"""The argument parser of the package's small commands (evaluate, render, analysis).

:class:`Parser` is argparse with two changes: an option may also be given Hydra's way,
``run_dir=runs/x`` for ``--run-dir runs/x`` (the training command takes ``key=value``
overrides, so the others accept them too), and a bad argument is one line on stderr with exit
status 2, instead of the usage text followed by the error.
"""

from __future__ import annotations

import argparse
import sys


class Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        # wide enough for each option and its help on one line
        kwargs.setdefault("formatter_class", lambda prog: argparse.HelpFormatter(prog, width=110,
                                                                                  max_help_position=32))
        super().__init__(*args, **kwargs)

    def parse_args(self, args=None, namespace=None):
        args = sys.argv[1:] if args is None else list(args)
        return super().parse_args([self._as_option(a) for a in args], namespace)

    def _as_option(self, arg: str) -> str:
        key, sep, value = arg.partition("=")
        option = "--" + key.replace("_", "-")
        if sep and not arg.startswith("-") and option in self._option_string_actions:
            return f"{option}={value}"
        return arg

    def error(self, message: str):
        self.exit(2, f"error: {message} (see {self.prog} --help)\n")


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1; got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1; got {value}")
    return value


def seed_int(text: str) -> int:
    """argparse type: a seed, an integer in 0..2**32-1 (what gymnasium's ``reset(seed=)`` takes)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer in 0..{2**32 - 1}; got {text!r}") from None
    if not 0 <= value < 2**32:
        raise argparse.ArgumentTypeError(f"expected an integer in 0..{2**32 - 1}; got {value}")
    return value
