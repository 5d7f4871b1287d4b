"""Verification experiments, one module each, run as `sfe verify NAME`.

An experiment module defines ``NAME`` (the CLI name), ``HELP`` (one line), ``Config`` (a frozen
dataclass on :class:`verification.experiment_config.RunOptions` with the experiment's own
settings), ``add_arguments(parser)`` (its options, defaults from ``Config``) and
``run(config) -> ExperimentResult`` (its rows, checked claims and other fields; ``to_json()``
is the JSON `sfe verify NAME --json` prints; it writes its report into ``config.out`` when given),
and optionally ``check(config)``, which raises :class:`~sysid.errors.WorkSizeError` for work
beyond the limits and which `sfe verify` calls before it stages any output, and
``USES_EXECUTOR = True`` when its tasks run on ``--workers``/``--scheduler``. Modules without
``NAME`` are an experiment's pieces (its report, ``*_report``).
"""
