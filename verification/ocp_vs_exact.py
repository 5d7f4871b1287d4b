"""What the OCP-versus-exact experiments share (`sfe verify ocp`, `sfe compare-ocp` and the
study's parts): the FRS window whose end states are recovered, the acceptance of an OCP time
against the exact one, and the JSON form of a number."""

from __future__ import annotations

import math

__all__ = ["T_FRS", "ACCEPT_REL", "finite_or_none"]

#: FRS window whose end states are recovered [s]
T_FRS = 0.1
#: an OCP time within this relative distance above the exact one is accepted (science §4);
#: a converged solve further above is a local minimum, not the optimum (the grid error at
#: N >= 20 is below 1e-2 of it, see compare-ocp's convergence table)
ACCEPT_REL = 5e-3


def finite_or_none(v) -> float | None:
    """``float(v)``, or None where it is not finite (JSON has no NaN)."""
    v = float(v)
    return v if math.isfinite(v) else None
