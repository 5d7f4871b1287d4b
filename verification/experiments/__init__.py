"""Verification experiments, one module each, run as `sfe verify NAME`.

Each module defines ``NAME`` (the CLI name), ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> dict`` (the JSON result; it writes its report into ``args.out`` when given).
"""
