"""Moved: the run directory is defined in :mod:`qdrl_torchrl.rundir` (layout, typed files, the one
CSV reader and writer). These names stay importable from here."""

from __future__ import annotations

from qdrl_torchrl.rundir import (  # noqa: F401
    CHECKPOINT,
    CONFIG,
    META,
    SUMMARY,
    VERSIONED_PACKAGES,
    RunFileError,
    add_to_meta,
    code_version,
    command_as_typed,
    make_meta,
    package_versions,
    read_config,
    read_json_object,
    read_meta,
    read_summary,
    record_resume,
    remove_empty_dirs,
    run_name,
    truncate_scalars,
    umask_mode,
    write_atomic,
    write_json,
)
