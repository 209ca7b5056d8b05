"""Where the package's Hydra configs lie.

The configs live in the repository's top-level ``conf/`` directory; an installed wheel ships them
as ``qdrl_torchrl/conf``. :data:`CONF_DIR` is the one that exists: the wheel's copy when the
package is installed from a wheel, the repository's ``conf/`` in a source checkout (a git
worktree on ``PYTHONPATH`` or an editable install).
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def config_dir() -> Path:
    """The directory holding ``config.yaml`` and the config groups."""
    candidates = (_PACKAGE / "conf", _PACKAGE.parent / "conf")
    for d in candidates:
        if (d / "config.yaml").is_file():
            return d
    raise FileNotFoundError(f"no config.yaml in {' or '.join(map(str, candidates))}; expected the "
                            "package's configs (reinstall qdrl_torchrl)")


CONF_DIR = config_dir()
