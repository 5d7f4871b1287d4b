"""Subcommands of `sfe`, one module each (discovered by verification.cli)."""
