"""Stepwise regression of the pitching moment over a polynomial pool (science §7)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from sysid.models import UQ_SIGNS
from sysid.ols import OLSResult, fit_metrics, ols
from sysid.preprocess import Prepared, concat

__all__ = ["candidate_pool", "StepwiseResult", "stepwise", "stepwise_moment", "pool_size",
           "STEPWISE_VARIABLES"]


def candidate_pool(variables: dict[str, np.ndarray], max_order: int = 4,
                   scales: dict[str, float] | None = None
                   ) -> tuple[list[str], np.ndarray, dict[str, float]]:
    """All monomials of the variables up to total degree ``max_order`` (no constant).

    Each variable is divided by a scale first (default: its largest magnitude) so the columns
    are O(1). Products of ``Uq_plus`` and ``Uq_minus`` (identically zero) are skipped.

    Parameters
    ----------
    variables : dict of name -> array (N,)
    max_order : int
    scales : dict of name -> float, optional
        Reuse the training scales for validation data.

    Returns
    -------
    names : list of str
        Like ``"Uq_plus^2*q"``.
    X : array, shape (N, m)
    scales : dict of name -> float
    """
    keys = list(variables)
    if scales is None:
        scales = {k: float(np.max(np.abs(variables[k]))) or 1.0 for k in keys}
    scaled = {k: np.asarray(variables[k], float) / scales[k] for k in keys}
    names, cols = [], []
    for deg in range(1, max_order + 1):
        for combo in itertools.combinations_with_replacement(keys, deg):
            if "Uq_plus" in combo and "Uq_minus" in combo:
                continue
            parts = []
            for k in dict.fromkeys(combo):
                c = combo.count(k)
                parts.append(k if c == 1 else f"{k}^{c}")
            names.append("*".join(parts))
            cols.append(np.prod([scaled[k] for k in combo], axis=0))
    return names, np.stack(cols, axis=1), scales


@dataclass(frozen=True)
class StepwiseResult:
    """Selected terms of :func:`stepwise` with the OLS fit of the final model.

    Attributes
    ----------
    terms : selected term names (besides the bias); history : list of ("add"|"drop", term, R^2)
    fit : :class:`OLSResult` of ``[1, terms]``; stop_reason : why the search ended
    validation : :func:`fit_metrics` on validation data (empty if none)
    """

    terms: list[str]
    history: list[tuple[str, str, float]]
    fit: OLSResult
    stop_reason: str
    validation: dict[str, float]


def _partial_f(rss_small: float, rss_big: float, n: int, p_big: int) -> float:
    dof = n - p_big
    return (rss_small - rss_big) / (rss_big / dof) if rss_big > 0 and dof > 0 else math.inf


def _rss(X: np.ndarray, y: np.ndarray) -> float:
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    e = y - X @ beta
    return float(e @ e)


def stepwise(X: np.ndarray, y: np.ndarray, names: list[str], max_terms: int = 15,
             f_in: float = 4.0, f_out: float = 3.9, X_val: np.ndarray | None = None,
             y_val: np.ndarray | None = None) -> StepwiseResult:
    """Forward-backward stepwise regression with an always-present bias (science §7).

    Each forward step adds the candidate with the largest RSS reduction if its partial F
    exceeds ``f_in``; each backward step drops the selected term with the smallest partial F
    if below ``f_out``. The search stops at ``max_terms`` terms, when no candidate passes
    ``f_in``, or when a term removed earlier would re-enter.

    Parameters
    ----------
    X : array, shape (N, m)
        Candidate columns (:func:`candidate_pool`).
    y : array, shape (N,)
    names : list of str, length m
    max_terms : int
    f_in, f_out : float
        Partial-F thresholds (``f_out < f_in`` avoids cycling).
    X_val, y_val : arrays, optional
        Validation data for the final model's metrics.
    """
    n, m = X.shape
    ones = np.ones((n, 1))
    selected: list[int] = []
    removed: set[int] = set()
    history: list[tuple[str, str, float]] = []
    tss = float(((y - y.mean()) ** 2).sum())
    rss = tss
    stop = "no candidate passes f_in"
    while True:
        if len(selected) >= max_terms:
            stop = f"reached {max_terms} terms"
            break
        Q, _ = np.linalg.qr(np.hstack([ones, X[:, selected]]))
        e = y - Q @ (Q.T @ y)
        R = X - Q @ (Q.T @ X)
        rr = np.einsum("ij,ij->j", R, R)
        gain = np.where(rr > 1e-12 * np.einsum("ij,ij->j", X, X) + 1e-300,
                        (R.T @ e) ** 2 / np.maximum(rr, 1e-300), -np.inf)
        gain[selected] = -np.inf
        j = int(np.argmax(gain))
        if not np.isfinite(gain[j]):
            break
        new_rss = rss - float(gain[j])
        if _partial_f(rss, new_rss, n, len(selected) + 2) < f_in:
            break
        if j in removed:
            stop = f"removed term {names[j]} would re-enter"
            break
        selected.append(j)
        rss = new_rss
        history.append(("add", names[j], 1 - rss / tss))
        # backward: drop the weakest term while it does not help
        while len(selected) > 1:
            base = np.hstack([ones, X[:, selected]])
            rss_full = _rss(base, y)
            drops = [_rss(np.delete(base, 1 + i, axis=1), y) for i in range(len(selected))]
            fs = [_partial_f(d, rss_full, n, len(selected) + 1) for d in drops]
            i = int(np.argmin(fs))
            if fs[i] >= f_out:
                break
            gone = selected.pop(i)
            removed.add(gone)
            rss = drops[i]
            history.append(("drop", names[gone], 1 - rss / tss))
    terms = [names[i] for i in selected]
    A = np.hstack([ones, X[:, selected]])
    fit = ols(A, y, ("1", *terms), has_bias=True, hac_lags=0)
    val: dict[str, float] = {}
    if X_val is not None and y_val is not None and len(y_val) > len(selected) + 2:
        Av = np.hstack([np.ones((len(y_val), 1)), X_val[:, selected]])
        val = fit_metrics(y_val, Av @ fit.theta, len(selected))
    return StepwiseResult(terms, history, fit, stop, val)


#: variables of the stepwise pool (:func:`stepwise_moment`)
STEPWISE_VARIABLES: tuple[str, ...] = ("Uq_plus", "Uq_minus", "q", "W", "Uq2")


def pool_size(n_variables: int, max_order: int) -> float:
    """Upper bound on the number of monomials of :func:`candidate_pool` (a float: no overflow).

    >>> pool_size(2, 4)
    14.0
    """
    return float(math.comb(n_variables + max_order, max_order) - 1)


def stepwise_moment(prep: Prepared, max_order: int = 4, max_terms: int = 15) -> StepwiseResult:
    """Stepwise regression of the measured ``M_y`` over the polynomial pool of
    ``Uq_plus, Uq_minus, q``, the collective deviation ``W = mean(w) - median(mean(w))`` and
    the rotor-thrust input ``Uq2 = w2^2 + w4^2 - w1^2 - w3^2`` (training segments; metrics also
    on the validation segments).

    Parameters
    ----------
    prep : Prepared
    max_order : int
        Highest total degree of the candidate monomials.
    max_terms : int
        Stop at this many terms (besides the bias).
    """
    (w_train,) = concat(prep.train, prep.w)
    ref = float(np.median(w_train.mean(axis=1)))

    def variables(segs):
        uq, q, w = concat(segs, prep.uq, prep.q, prep.w)
        return {"Uq_plus": np.maximum(uq, 0.0), "Uq_minus": np.minimum(uq, 0.0), "q": q,
                "W": w.mean(axis=1) - ref, "Uq2": (w * w) @ UQ_SIGNS}

    names, X, scales = candidate_pool(variables(prep.train), max_order)
    (y,) = concat(prep.train, prep.moment)
    X_val = y_val = None
    if prep.validation:
        _, X_val, _ = candidate_pool(variables(prep.validation), max_order, scales)
        (y_val,) = concat(prep.validation, prep.moment)
    return stepwise(X, y, names, max_terms=max_terms, X_val=X_val, y_val=y_val)
