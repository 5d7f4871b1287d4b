"""Authority check: does a model make the accelerations that the flight made at full stick?

A model's own fit statistics cannot tell a closed-loop-biased model from a right one (science
§10): in rate mode both fit the small corrections of free flight about equally. Full-stick
events can, because there the mixer saturates and the motion follows the motors. For each event
(a full-stick manoeuvre of :func:`sysid.manoeuvres.detect_manoeuvres`):

* the measured peak pitch acceleration towards the manoeuvre within its window, from the gyro
  low-passed at ``cutoff_hz`` (30 Hz, zero phase) and differentiated;
* the model's acceleration ``model.moment(w) / I_yy`` at the same instant, at the logged rotor
  signals passed through the model's lags and the same low-pass (so that both sides have the
  same bandwidth);
* their ratio (measured / model): 1 for a model with the right authority, above 1 for a model
  with too little.

Beside it, the rate change over ``H`` = 0.05, 0.1, 0.2 s predicted from the logged commands
(the integral of the model's acceleration, unfiltered) against the measured change, from every
sample of the events' windows: ``R^2 = 1 - SSE / SST`` pooled over the events. A negative
``R^2`` means the model predicts the flight's rate changes worse than "no change".
"""

from __future__ import annotations

import math

import numpy as np

from sysid.preprocess import Prepared, derivative, lowpass

__all__ = ["AUTHORITY_CUTOFF_HZ", "RATE_HORIZONS_S", "authority_check", "authority_text"]

#: low-pass of the gyro and of the model's acceleration [Hz]
AUTHORITY_CUTOFF_HZ = 30.0
#: horizons of the rate-change prediction [s]
RATE_HORIZONS_S: tuple[float, ...] = (0.05, 0.1, 0.2)


def _model_accel(prep: Prepared, model) -> np.ndarray:
    """The model's acceleration [rad/s^2] at the log's rotor signals through its lags (K,)."""
    p = prep
    if prep.w_hold is not None:
        p = prep.with_lag(model.tau_s)
    return np.asarray(model.moment(p.w), float) / float(model.I_yy)


def authority_check(prep: Prepared, model, events: list[tuple],
                    window_s: float = 0.2, cutoff_hz: float = AUTHORITY_CUTOFF_HZ,
                    horizons_s: tuple[float, ...] = RATE_HORIZONS_S) -> dict:
    """Measured against modelled full-stick acceleration (module docstring).

    Parameters
    ----------
    prep : Prepared
        The log on the uniform grid (:func:`sysid.preprocess.prepare`); for a motor-command
        log its rotor signals are lagged with the model's ``tau_s`` here.
    model : PitchModel
        In the units of the log's rotor signals; ``moment`` and ``I_yy`` are used.
    events : list of (t_start [s, log time], direction +1 up / -1 down[, t_full [s]])
        With ``t_full``, the time the stick reached full deflection, the window runs from the
        start to ``window_s`` after it (a slow move of the stick would otherwise leave the
        full-stick response outside the window).
    window_s : float
        Span after each start (or each ``t_full``) searched for the peak and used for the rate
        changes [s].
    cutoff_hz : float
        Zero-phase low-pass of both accelerations [Hz].
    horizons_s : tuple of float
        Horizons of the rate-change prediction [s].

    Returns
    -------
    dict
        ``{"events": [{"t_start_s", "direction", "t_peak_s", "measured_rad_s2",
        "model_rad_s2", "ratio"}], "ratio_median": {"up", "down"}, "rate_change_r2":
        {"0.05": ..., ...}, "cutoff_hz", "window_s", "n_events"}``; medians and R^2 are None
        without events.
    """
    rate = prep.config.rate_hz
    dt = 1.0 / rate
    acc = derivative(lowpass(prep.q, rate, cutoff_hz), dt)
    raw = _model_accel(prep, model)
    mod = lowpass(raw, rate, cutoff_hz)
    cum = np.concatenate([[0.0], np.cumsum(raw) * dt])
    rows, windows = [], []
    for t0, d, *full in events:
        t_end = (full[0] if full else t0) + window_s
        idx = np.flatnonzero((prep.t >= t0) & (prep.t <= t_end))
        if idx.size < 2:
            continue
        k = idx[int(np.argmax(d * acc[idx]))]
        ratio = acc[k] / mod[k] if d * mod[k] > 0 else math.inf
        rows.append({"t_start_s": float(t0), "direction": "up" if d > 0 else "down",
                     "t_peak_s": float(prep.t[k] - t0), "measured_rad_s2": float(acc[k]),
                     "model_rad_s2": float(mod[k]), "ratio": float(ratio)})
        windows.append(idx)
    medians = {}
    for name in ("up", "down"):
        r = [x["ratio"] for x in rows if x["direction"] == name]
        medians[name] = float(np.median(r)) if r else None
    r2 = {}
    for h in horizons_s:
        n = int(round(h / dt))
        starts = [w[w + n < prep.t.size] for w in windows]
        s = np.concatenate(starts) if starts else np.zeros(0, np.intp)
        if s.size < 3:
            r2[f"{h:g}"] = None
            continue
        meas = prep.q[s + n] - prep.q[s]
        pred = cum[s + n] - cum[s]
        sst = float(np.sum((meas - meas.mean()) ** 2))
        r2[f"{h:g}"] = 1.0 - float(np.sum((meas - pred) ** 2)) / sst if sst > 0 else None
    return {"events": rows, "ratio_median": medians, "rate_change_r2": r2,
            "cutoff_hz": cutoff_hz, "window_s": window_s, "n_events": len(rows)}


def authority_text(check: dict) -> str:
    """One clause of an :func:`authority_check` result: the median ratios and the 0.05 s
    rate-change R^2."""
    ratio = ", ".join(f"{k} {v:.2f}" for k, v in check["ratio_median"].items() if v is not None)
    r2 = check["rate_change_r2"].get("0.05")
    return (f"measured / model peak acceleration {ratio}; R2 of the 0.05 s rate change "
            + ("n/a" if r2 is None else f"{r2:.2f}"))
