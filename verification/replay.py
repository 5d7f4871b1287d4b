"""Closed-loop replay of a pilot's logged stick, with and without the safety filter
(``sfe protect``, SPEC §12).

The logged stick drives a simulated drone, sample by sample:

1. the log's **rate curve** turns the stick into a rate setpoint
   (:func:`sysid.rate_settings.rate_curve`);
2. the **rate PID** (the log's gains, :func:`sysid.rate_settings.rate_pid`) turns the rate
   error into a differential ``dU``;
3. the **mixer** adds ``dU / 4`` per motor (its sign in the axis) to the collective. As
   Betaflight's airmode does, it shifts the collective so that the mix fits the motor range,
   then it clips each motor to its limits (a degraded motor to its cut maximum);
4. the model's **plant** flies the commands with its rotor lags (:class:`reach.plant.Plant`,
   the exact step).

The collective is the logged mean motor command, moved onto the model's rotor range at the
same place within the range (the identity for a model identified from the log's motor
commands, whose range is the log's motor output range). The protected
run puts :class:`reach.protection.ProtectionFilter` between steps 1 and 2; it keeps its lumped
model within ``(1 - guard) T_back`` (:class:`ReplayConfig`), to cover that model's mismatch
with the plant. The filter takes
the lumped command the pilot's setpoint would give, ``u = M(cmd) / I``, and the state
``(theta, q, a = M(w) / I)``. Where it intervenes, the setpoint becomes the rate loop's bang
(+-1998 deg/s, the PID saturates: full differential), or 0 where the recovery's plan has
ended. A degraded rotor (``Degrade``) has its maximum cut from a time on. The filter is told
of the fault at its onset: it uses the degraded lumped model from then on, and so does
``t*``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sysid.flight_log import FlightLog
from sysid.models import PitchModel
from verification.replay_config import (
    Degrade,
    ReplayConfig,
    degraded_lumped,
    parse_degrade,
)

__all__ = ["Degrade", "ReplayConfig", "Replay", "degraded_lumped", "parse_degrade",
           "replay_log"]


@dataclass(frozen=True)
class Replay:
    """A replay: times (K + 1,) [s] and, per scenario (``"nominal"``, ``"degraded"``) and run
    (``"unprotected"``, ``"protected"``), the arrays ``theta, q, a, t_star`` (K + 1,) and
    ``sp_pilot, sp, intervened, in_frs`` (K,) [rad, rad/s, rad/s^2, s]: ``runs[scenario][run]``;
    ``summary`` JSON-ready (:mod:`verification.replay_summary`)."""

    t: np.ndarray
    runs: dict
    summary: dict


def replay_log(log: FlightLog, model: PitchModel, config: ReplayConfig | None = None,
               progress=None, nominal_too: bool = False) -> Replay:
    """Replay ``log``'s stick on ``model`` with and without the filter (module docstring):
    the drone of ``config.degrade`` (nominal without it), and with ``nominal_too`` the nominal
    drone as well, in the same run. ``progress`` wraps the step iterator (e.g. a tqdm bar)."""
    from verification.replay_loop import fly, inputs
    from verification.replay_summary import summarize

    cfg = config or ReplayConfig()
    degrades = (cfg.degrade,) if cfg.degrade is None or not nominal_too else (None, cfg.degrade)
    setup = inputs(log, model, cfg, degrades)
    runs = fly(setup, cfg, progress)
    return Replay(setup.t, runs, summarize(setup, runs, cfg))
