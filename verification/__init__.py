"""Application layer: closed-form references, metrics, experiments, reports and the `sfe` CLI."""
