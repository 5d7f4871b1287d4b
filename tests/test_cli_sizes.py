"""Work that cannot fit or would run for hours is refused up front: status 2, one line."""

import pytest

from verification.cli import main

BIG = "1000000000"

CASES = [
    (["frs", "--model", "neutral", "--n-traj", BIG], "--max-memory-gb"),
    (["frs", "--model", "neutral", "--n-traj", "10000000"], "--max-memory-gb"),
    (["brs", "--model", "neutral", "--n-traj", BIG], "--max-memory-gb"),
    (["brs", "--model", "neutral", "--n-traj", "10000000"], "--max-memory-gb"),
    (["frs-sweep", "--n-traj", BIG], "--max-memory-gb"),
    (["frs-sweep", "--n-traj", "10000000"], "--max-memory-gb"),
    (["frs-tune", "--model", "neutral", "--n-traj", BIG], "--max-memory-gb"),
    (["frs-tune", "--model", "neutral", "--n-traj", "10000000"], "--max-memory-gb"),
    (["brs-map", "--model", "neutral", "--n", "5000"], "--max-memory-gb"),
    (["brs-map", "--model", "neutral", "--n", "100000"], "--max-memory-gb"),
    (["frs", "--model", "neutral", "--dt", "5e-324"], "--max-"),
    (["frs", "--model", "neutral", "--T", "1e308"], "--max-"),
    (["simulate", "--model", "neutral", "--input", "up", "--T", "1e308"], "--max-"),
    (["verify", "brs-grid", "--domain", "1e308"], "--max-"),
    (["simulate", "--model", "neutral", "--input", "up", "--T", "0.1", "--dt", "1e-12"],
     "--max-"),
    (["brs", "--model", "neutral", "--dt", "1e-9"], "--max-"),
    (["frs", "--model", "neutral", "--T", "1e4"], "--max-"),
    (["frs", "--model", "neutral", "--realizations", BIG], "--max-steps"),
    (["brs", "--model", "neutral", "--n-traj", "1000000"], "--max-steps"),
    (["brs", "--model", "neutral", "--wraps", "1000000"], "--max-steps"),
    (["brs-map", "--model", "neutral", "--law", "thesis", "--dt", "1e-9"], "--max-steps"),
    (["simulate", "--model", "neutral", "--input", "up", "--T", "1e6"], "--max-steps"),
    (["brs-map", "--model", "neutral", "--a", "1e308"], "bang accelerations"),
    (["brs-map", "--model", "neutral", "--q", "-20000", "20000"], "plausible range"),
    (["brs-map", "--model", "double-integrator", "--a", "1"], "--a"),
    (["brs", "--model", "neutral", "--t-max", "1e308"], "--max-steps"),
    (["frs", "--model", "neutral", "--seed", "-1"], "--seed"),
]


@pytest.mark.parametrize("argv,needle", CASES, ids=[" ".join(c[0]) for c in CASES])
def test_refused_up_front(capsys, argv, needle):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and needle in err


def test_limits_can_be_raised(capsys):
    # the refusal is a limit, not a verdict: raising it runs the work
    argv = ["frs", "--model", "neutral", "--n-traj", "100", "--json"]
    assert main(argv + ["--max-steps", "1e3"]) == 2
    assert "--max-steps" in capsys.readouterr().err
    assert main(argv + ["--max-steps", "1e8"]) == 0


def test_study_work_counts_every_part_that_runs_and_only_those():
    from reach.uncertain_frs import BYTES_PER_END_STATE
    from verification.study import StudyConfig, study_work
    from verification.study_uncertain import STUDY_DRAWS

    base = dict(models=("neutral", "forward", "aft"), n_traj=500)
    total = study_work(StudyConfig(**base))
    alone = {p: study_work(StudyConfig(**base, parts=(p,)))
             for p in ("frs", "windows", "tuning", "brs", "envelope", "uncertain")}
    assert sum(s for _, s in alone.values()) == pytest.approx(total[1], rel=1e-12)
    assert max(m for m, _ in alone.values()) == total[0]
    assert study_work(StudyConfig(**base, parts=("ocp",))) == (0.0, 0.0)
    # every draw of every model keeps its n_traj end states, and at least touches each
    mem, steps = alone["uncertain"]
    assert mem >= STUDY_DRAWS * 500 * BYTES_PER_END_STATE
    assert steps >= 3 * STUDY_DRAWS * 500
    assert steps > 0.3 * total[1]          # the part the old count left out is not small
