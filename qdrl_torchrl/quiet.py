"""Keep the commands' output to what they say themselves.

Two libraries talk on their own: pybullet prints its build banner from C (to stderr; stdout in
some builds) when it is imported, and TorchRL logs INFO lines (with colour codes, even into a log file) through its
``torchrl`` logger. :func:`import_pybullet` imports pybullet with file descriptor 1 pointed at
``/dev/null``; :func:`quiet_torchrl` raises the ``torchrl`` logger to WARNING (unless
``RL_LOGGING_LEVEL`` asks otherwise) and drops the colour codes when its stream is not a terminal.
"""

from __future__ import annotations

import ctypes
import logging
import os
import sys


def import_pybullet():
    """``import pybullet`` without its build banner; returns the module."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = {fd: os.dup(fd) for fd in (1, 2)}
    except OSError:  # a closed descriptor: nothing to silence
        import pybullet

        return pybullet
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in saved:
            os.dup2(devnull, fd)
        import pybullet

        ctypes.CDLL(None).fflush(None)  # a banner may sit in C's stdio buffers when piped
    finally:
        for fd, copy in saved.items():
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)
    return pybullet


def quiet_torchrl() -> None:
    """TorchRL's logger: WARNING and up, plain text when not writing to a terminal."""
    import torchrl  # noqa: F401  (creates the logger and its handler)

    logger = logging.getLogger("torchrl")
    if "RL_LOGGING_LEVEL" not in os.environ:
        logger.setLevel(logging.WARNING)
    for handler in logger.handlers:
        stream = getattr(handler, "stream", None)
        if not (stream is not None and hasattr(stream, "isatty") and stream.isatty()):
            handler.setFormatter(logging.Formatter("%(asctime)s [%(name)s][%(levelname)s] %(message)s"))
