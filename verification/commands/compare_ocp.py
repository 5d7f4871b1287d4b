"""`sfe compare-ocp`: OCP methods side by side against the exact solution
(:mod:`verification.ocp_compare`)."""

from __future__ import annotations

from ocp.methods import ALLOWED_METHODS
from ocp.settings import WARM_STARTS
from ocp.target import DEFAULT_WRAPS
from verification import io
from verification.cli_common import (
    add_model_args,
    add_output_args,
    check_work,
    emit,
    int_at_least,
    models_from_args,
    positive_float,
    progress,
)

#: defaults shown in the help (those of CompareConfig)
_DEFAULTS = {"n": 50, "N": 80, "N_list": (10, 20, 40, 80, 160), "n_convergence": 5,
             "per_motor_n": 3}


def register(sub) -> None:
    from verification.ocp_compare import DEFAULT_METHODS

    p = sub.add_parser("compare-ocp", help="OCP methods (transcriptions, integrators, "
                       "solvers, grids, starts) against the exact solution",
                       description="Solve FRS end states with every OCP method from every "
                       "start and compare with the exact two-switch minimum time: errors, "
                       "success, iterations, solve and build times, convergence with N, a "
                       "Pareto figure; per-motor against a finer reference (science §4).")
    add_model_args(p)
    p.add_argument("--methods", nargs="+", default=list(DEFAULT_METHODS),
                   help=f"methods ({' '.join(DEFAULT_METHODS)}); forms: {ALLOWED_METHODS}")
    p.add_argument("--starts", nargs="+", default=list(WARM_STARTS),
                   help=f"starts ({' '.join(WARM_STARTS)})")
    p.add_argument("--n", type=int_at_least(3), default=_DEFAULTS["n"],
                   help=f"FRS states, the two corners first ({_DEFAULTS['n']})")
    p.add_argument("--N", type=int_at_least(2), default=_DEFAULTS["N"],
                   help=f"intervals of the main comparison ({_DEFAULTS['N']})")
    p.add_argument("--N-list", dest="N_list", type=int_at_least(2), nargs="+",
                   default=list(_DEFAULTS["N_list"]),
                   help="intervals of the convergence study (10 20 40 80 160)")
    p.add_argument("--convergence-states", dest="n_convergence", type=int_at_least(1),
                   default=_DEFAULTS["n_convergence"],
                   help=f"states of the convergence study ({_DEFAULTS['n_convergence']})")
    p.add_argument("--per-motor-states", dest="per_motor_n", type=int_at_least(0),
                   default=_DEFAULTS["per_motor_n"],
                   help=f"FRS states of the per-motor comparison, 0 to skip "
                   f"({_DEFAULTS['per_motor_n']})")
    p.add_argument("--wraps", type=int_at_least(0), default=DEFAULT_WRAPS,
                   help=f"angle wraps ({DEFAULT_WRAPS})")
    p.add_argument("--dt", type=positive_float, default=0.001,
                   help="step of the FRS sampler [s] (0.001)")
    p.add_argument("--seed", type=int_at_least(0), default=0, help="FRS sampler seed (0)")
    add_output_args(p)
    p.set_defaults(func=run)


def _cell(v):
    """A CSV cell: lists joined by spaces, status counts as "status n; ..."."""
    if isinstance(v, dict):
        return "; ".join(f"{k} {n}" for k, n in v.items())
    if isinstance(v, list):
        return " ".join(str(x) for x in v)
    return v


def run(args) -> None:
    from verification.ocp_compare import CompareConfig, compare, compare_work

    cfg = CompareConfig(methods=tuple(args.methods), n=args.n, N=args.N,
                        N_list=tuple(args.N_list), n_convergence=args.n_convergence,
                        starts=tuple(args.starts), per_motor_n=args.per_motor_n,
                        wraps=args.wraps, seed=args.seed, dt=args.dt)
    methods = cfg.parsed()                          # bad names: status 2 before any work
    (pm,) = models_from_args(args)
    mem, steps = compare_work(cfg)
    check_work(args, f"compare-ocp with {len(methods)} methods x {cfg.n} states x "
               f"{len(cfg.starts)} starts", memory_bytes=mem, steps=steps)
    res = compare(pm, cfg, progress=lambda it, desc: progress(it, args, desc=desc)).to_json()
    if args.out is not None:
        from verification.ocp_compare_report import convergence_figure, markdown, pareto_figure

        with io.staged(args.out) as d:
            io.write_json(d / "ocp_compare.json", res)
            table = [{k: _cell(v) for k, v in r.items()} for r in res["summary"]]
            io.write_csv(d / "ocp_compare_summary.csv", table,
                         list(dict.fromkeys(k for r in table for k in r)))
            io.write_csv(d / "ocp_compare_rows.csv", res["rows"])
            io.write_figure(d / "ocp_compare_convergence.png", convergence_figure(res))
            io.write_figure(d / "ocp_compare_pareto.png", pareto_figure(res))
            io.write_text(d / "ocp_compare_report.md", markdown(res))
    fw = res["fastest_within"]
    lines = [f"{r['method']:>16} {r['start']:>8}  "
             + (f"optimal {r['success_rate']:4.0%}  max err {r['max_rel_error'] or 0:.2e}  "
                f"median solve {1e3 * r['median_solve_s']:7.2f} ms"
                if r["applicable"] else f"not applicable: {r['reason']}")
             for r in res["summary"]]
    lines.append("fastest within 0.1 %: " + (f"{fw['method']} ({fw['start']} start)"
                                              if fw else "none"))
    emit(args, {k: v for k, v in res.items() if k != "rows"}, "\n".join(lines))
