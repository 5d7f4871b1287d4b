"""The log study's protection part: each log's stick replayed in closed loop on its identified
model, with and without the safety filter, nominal and with a degraded rotor
(:mod:`verification.replay`)."""

from __future__ import annotations

from verification.study_config import PartResult, StudyConfig

__all__ = ["part_protection"]


def part_protection(cfg: StudyConfig) -> PartResult:
    """Replay every log at ``cfg.protect_T_back`` with ``cfg.protect_degrade``; a log that
    cannot be replayed (no rate settings, a fault after its end) is listed as skipped, with
    the reason."""
    from sysid.errors import InputError, LogError
    from sysid.logs import read_log
    from sysid.models import load_model
    from verification.replay import ReplayConfig, parse_degrade, replay_log
    from verification.replay_report import replay_rows

    rcfg = ReplayConfig(T_back=cfg.protect_T_back, T_forward=cfg.T, n_traj=cfg.n_traj,
                        degrade=parse_degrade(cfg.protect_degrade))
    runs, skipped = [], []
    for path, spec in zip(cfg.logs, cfg.models):
        model = load_model(spec, "own")
        try:
            rep = replay_log(read_log(path), model, rcfg, nominal_too=True)
        except (LogError, InputError) as exc:
            skipped.append({"log": str(path), "model": model.name, "reason": str(exc)})
            continue
        runs.append((str(path), model.name, rep))
    rows = [{"log": p, "model": n, **r} for p, n, rep in runs for r in replay_rows(rep.summary)]
    summary = {"protection": [{"log": p, "model": n, **rep.summary} for p, n, rep in runs],
               "protection_skipped": skipped}
    return PartResult(summary, {"protection": rows}, _render(runs, skipped))


def _render(runs: list, skipped: list[dict]):
    from verification import io
    from verification.replay_report import replay_figure, replay_text
    from verification.report import Report

    rep = Report("")
    for path, name, r in runs:
        rep.text(f"{path} on {name}: " + replay_text(r.summary) + " Rerun with `sfe protect LOG "
                 "--model MODEL.toml --T-back T --degrade M:F@T --nominal-too --out DIR` "
                 "(docs/protection.md).")
        for sc in r.runs:
            rep.add_figure(f"protection_{io.safe_name(name)}_{sc}.png", replay_figure(r, sc),
                           f"{name}, {sc}: t* of the replayed drone with and without the "
                           "safety filter, and the setpoints")
    for s in skipped:
        rep.text(f"{s['log']}: not replayed: {s['reason']}.")
    return rep
