"""Verification experiments, one module each, run as `sfe verify NAME`.

Each module defines ``NAME`` (the CLI name), ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> dict`` (the JSON result; it writes its report into ``args.out`` when given), and
optionally ``check(args)``, which raises :class:`~sysid.errors.WorkSizeError` for work beyond the
limits and which `sfe verify` calls before it stages any output.
"""
