"""Claims of the level-set reports, checked on a run's rows: each is a dict ``{"claim", "held",
"detail"}`` with ``held`` None where the run cannot test it. Both level-set experiments
(:mod:`verification.experiments.levelset`, :mod:`verification.levelset_lumped`) judge their
claims here, on the unrounded numbers."""

from __future__ import annotations

__all__ = ["falls_as_n_grows", "smaller_everywhere", "claim"]


def claim(text: str, held: bool | None, detail: str) -> dict:
    """One checked claim."""
    return {"claim": text, "held": held, "detail": detail}


def falls_as_n_grows(text: str, grids: list[int], series: list[tuple[float, list[float]]],
                     fmt: str = ".3f") -> dict:
    """``text`` holds when every series (per window T [s], values by increasing grid size)
    strictly decreases; the detail shows the failing series, else all of them [%]."""
    if len(grids) < 2:
        return claim(text, None, "one grid size only")
    fails = [(T, e) for T, e in series if any(b >= a for a, b in zip(e, e[1:]))]
    return claim(text, not fails, "; ".join(
        f"T = {T:g} s: {' -> '.join(f'{v:{fmt}}' for v in e)} %" for T, e in (fails or series)))


def smaller_everywhere(text: str, pairs: list[tuple[int, float, float, float]],
                       fmt: str = ".3f") -> dict:
    """``text`` holds when ``a < b`` for every ``(N, T, a, b)``; the detail counts the cases
    and lists those where it does not [%]."""
    worse = [p for p in pairs if p[2] >= p[3]]
    return claim(text, not worse, f"{len(pairs) - len(worse)} of {len(pairs)} cases" + (
        "; not at " + ", ".join(f"N = {n}, T = {T:g} s ({a:{fmt}} vs {b:{fmt}} %)"
                                for n, T, a, b in worse) if worse else ""))
