"""Bad input to `sfe study` and `sfe verify`: status 2 and one line naming the problem, before
any work is done or any file is written."""

import pytest

from verification.cli import main


def run(argv, capsys):
    code = main([str(a) for a in argv])
    return code, capsys.readouterr().err


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("argv,needle", [
    (["--realizations", "1000000000"], "1.67e+17 steps"),   # 96 sets x 1e9 x ~1.7e3 steps
    (["--realizations", "1e9"], "not an integer"),
    (["--realizations", "1"], "must be >= 2"),
    (["--max-steps", "1000"], "--max-steps"),
])
def test_frs_mc_refuses_work_beyond_the_limits_up_front(tmp_path, capsys, argv, needle):
    code, err = run(["verify", "frs-mc", "--out", tmp_path / "o"] + argv, capsys)
    assert code == 2 and needle in one_line(err)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("body,needle", [
    ("n_traj = 1000000000", "--max-memory-gb"),
    ("brs_n_traj = 100000000000", "--max-"),
    ('parts = ["frs", "maps"]', "parts: 'maps' is unknown"),
    ("parts = []", "parts: the list is empty"),
    ("models = []", "models: the list is empty"),
    ("actuators = []", "actuators: the list is empty"),
    ("dt = 0.5", "dt = 0.5 is invalid"),
    ("dt = 0", "dt = 0.0 is invalid"),
    ("T = 1e300", "every window"),
    ("n_traj = true", "must be an integer"),
    ("tune_realizations = 0", "tune_realizations"),
    ('models = ["nowhere.toml"]', "nowhere.toml"),
])
def test_bad_study_settings(tmp_path, capsys, body, needle):
    cfg = tmp_path / "s.toml"
    cfg.write_text(body + "\n")
    code, err = run(["study", "--config", cfg, "--out", tmp_path / "o"], capsys)
    assert code == 2 and needle in one_line(err)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("make,needle", [
    (lambda p: None, "does not exist"),
    (lambda p: p.mkdir(), "not a regular file"),
    (lambda p: p.write_bytes(b"\xff\xfe models"), "not UTF-8"),
])
def test_bad_study_file(tmp_path, capsys, make, needle):
    cfg = tmp_path / "s.toml"
    make(cfg)
    code, err = run(["study", "--config", cfg, "--out", tmp_path / "o"], capsys)
    assert code == 2 and needle in one_line(err)


@pytest.mark.parametrize("args,needle", [(["--jobs", "0"], "must be >= 1"),
                                         (["--jobs", "two"], "not an integer")])
def test_study_jobs_must_be_a_positive_integer(tmp_path, capsys, args, needle):
    code, err = run(["study", *args, "--out", tmp_path / "o"], capsys)
    assert code == 2 and needle in one_line(err)
    assert not (tmp_path / "o").exists()
