import base64
import io
import json
import re
import shutil
import subprocess
from html.parser import HTMLParser

import matplotlib.image as mpimg
import pytest

from ocp.target import DEFAULT_WRAPS
from verification.cli import main

SMALL = """
[study]
models = ["neutral", "forward"]
actuators = ["none", "default"]
windows = [0.05, 0.1]
n_traj = 300
tune_pc = [0.1, 0.5]
tune_nswitch = [100.0]
tune_realizations = 2
tune_n_traj = 200
brs_n_traj = 40
ocp_n = 3
"""


def exit_code(argv):
    return main(argv)


class ImgCollector(HTMLParser):
    def __init__(self):
        super().__init__()
        self.srcs, self.tags = [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        if tag == "img":
            self.srcs.append(dict(attrs)["src"])


def check_html(path):
    text = path.read_text()
    assert text.startswith("<!DOCTYPE html>") and text.rstrip().endswith("</html>")
    p = ImgCollector()
    p.feed(text)
    assert p.srcs and "table" in p.tags
    for src in p.srcs:
        assert src.startswith("data:image/png;base64,")           # self-contained
        img = mpimg.imread(io.BytesIO(base64.b64decode(src.split(",", 1)[1])), format="png")
        assert img.ndim == 3 and img.shape[0] > 50 and img.shape[1] > 50
    assert not re.search(r"(src|href)=['\"]https?://", text)       # nothing fetched online


pytestmark = [pytest.mark.usefixtures("fixed_code_hash"),
              pytest.mark.xdist_group("study")]  # one worker builds the module fixtures


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    cfg = root / "study.toml"
    cfg.write_text(SMALL)
    out = root / "out"
    assert main(["study", "--out", str(out), "--config", str(cfg), "--quiet"]) == 0
    return cfg, out


def test_study_outputs(small_study):
    _, out = small_study
    s = json.loads((out / "summary.json").read_text())
    keys = {"model", "actuator", "T_s", "scheme", "area_rad2_s", "area_deg2_s", "theta_min_deg",
            "theta_max_deg", "q_min_deg_s", "q_max_deg_s", "centroid_deg"}
    assert len(s["frs"]) == 4 and all(set(r) == keys for r in s["frs"])
    # the thesis reproductions name the thesis' scheme; the envelope, the library default
    assert {r["scheme"] for r in s["frs"]} == {"euler"}
    for part in ("windows", "tuning", "brs", "brs_maps", "envelope", "uncertain", "ocp",
                 "ocp_compare", "verification"):
        assert s[part]
    # thesis law, exact law without flips, exact law with the default flips, per model
    assert {(r["law"], r["wraps"]) for r in s["brs"]} == {("thesis", None), ("optimal", 0),
                                                          ("optimal", DEFAULT_WRAPS)}
    effects = {(e["model"], e["effect"]) for e in s["brs_effects"]}
    assert effects == {(m, e) for m in ("neutral", "forward")
                       for e in ("exact law", "angle flips")}
    for name in ("frs", "windows", "tuning_best", "brs_return_times", "ocp_rows"):
        assert (out / "tables" / f"{name}.csv").read_text().count("\n") >= 2
    check_html(out / "report.html")
    md = (out / "report.md").read_text()
    # thesis Table XII areas (SPEC, typed here), each beside ours within the sampler's spread
    published = {"neutral": 116.52, "forward": 42.90}
    areas = {r["model"]: r for r in s["frs_vs_thesis"] if r["quantity"] == "area [rad^2/s]"}
    assert {m: r["thesis"] for m, r in areas.items()} == published
    assert all(abs(r["ours"] / r["thesis"] - 1) < 0.05 for r in areas.values())
    assert "Table XII" in md and "116.5" in md and "![" in md
    for ref in re.findall(r"\]\((figures/[^)]+)\)", md):
        assert (out / ref).exists()


def test_study_rerun_reuses_and_resumes(small_study, capsys):
    cfg, out = small_study
    assert main(["study", "--out", str(out), "--config", str(cfg), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert set(s["reused_parts"]) == {"frs", "windows", "tuning", "brs", "brs_maps", "envelope",
                                      "uncertain", "ocp", "ocp_compare", "verification"}
    # an interrupted run: one part's result missing -> only that part runs again
    victim = next((out / ".cache").glob("windows-*.json"))
    victim.unlink()
    assert main(["study", "--out", str(out), "--config", str(cfg), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert "windows" not in s["reused_parts"] and "frs" in s["reused_parts"]
    assert not list(out.rglob(".*.tmp"))


@pytest.mark.parametrize("body,needle", [
    ('models = ["sideways"]', "unknown model"),
    ("windows = [-0.1]", "window"),
    ('methods = ["pid"]', "unknown"),
    ("colour = 3", "unknown key"),
    ("models = [", "TOML"),
])
def test_bad_study_file(tmp_path, capsys, body, needle):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(body + "\n")
    code = exit_code(["study", "--out", str(tmp_path / "o"), "--config", str(cfg)])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "report.html").exists()


@pytest.mark.slow
def test_default_study_renders_in_chromium(tmp_path):
    out = tmp_path / "study"
    assert main(["study", "--out", str(out), "--quiet"]) == 0
    check_html(out / "report.html")
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("chromium not installed: HTML validated and figures decoded only")
    shot = tmp_path / "shot.png"
    subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu",
                    "--disable-background-networking", "--disable-component-update",
                    "--no-first-run", "--disable-sync", f"--user-data-dir={tmp_path / 'u'}",
                    f"--screenshot={shot}", "--window-size=1200,1600",
                    (out / "report.html").as_uri()], check=True, timeout=120,
                   capture_output=True)
    img = mpimg.imread(shot)
    assert img.shape[0] >= 1000 and img.std() > 0.01     # something was drawn


CUSTOM = """
[study]
models = ["{model}"]
actuators = ["none", "updated"]
T = 0.08
windows = [0.04, 0.08]
dt = 0.002
n_traj = 200
tune_pc = [0.1, 0.5]
tune_nswitch = [100.0]
tune_realizations = 2
tune_n_traj = 100
brs_n_traj = 20
seed = 3
parts = ["frs", "windows", "tuning", "brs", "brs_maps"]
"""


def _custom_model(tmp_path):
    from importlib import resources

    text = resources.files("sysid").joinpath("data/configs/aft.toml").read_text()
    text = text.replace('name = "aft"', 'name = "my-quad"').replace("I_yy = 0.00112",
                                                                      "I_yy = 0.0013")
    path = tmp_path / "my-quad.toml"
    path.write_text(text)
    return path


def _section(md: str, title: str) -> str:
    start = md.index(f"## {title}")
    nxt = md.find("\n## ", start + 1)
    return md[start:nxt if nxt > 0 else None]


def test_study_text_follows_the_run(tmp_path):
    """Another model, actuator set, window, dt and seed: the text says what the run did."""
    cfg = tmp_path / "study.toml"
    cfg.write_text(CUSTOM.format(model=_custom_model(tmp_path)))
    out = tmp_path / "out"
    assert main(["study", "--out", str(out), "--config", str(cfg), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    md = (out / "report.md").read_text()
    assert set(s) >= {"frs", "windows", "tuning", "brs", "brs_maps"}
    assert "ocp" not in s and "## Optimal control" not in md
    # settings as run: dt, T, seed, actuator set, model name
    assert "dt = 0.002 s" in md and "dt = 0.001" not in md and "1 ms" not in md
    assert "T = 0.08 s" in md and "seed 3" in md
    assert {r["model"] for r in s["frs"]} == {"my-quad"}
    for title in ("MC-parameter tuning", "Return times", "Grid BRS maps"):
        sec = _section(md, title)
        assert "updated actuator set" in sec and "default actuator" not in sec
    # the Table XII comparison needs the thesis' model, T and dt: none of them here
    assert s["frs_vs_thesis"] == [] and "Table XII" not in md
    # numbers in the text are the summary's
    frs = _section(md, "FRS per configuration")
    for r in s["frs"]:
        assert f"{r['area_rad2_s']:.4g}" in frs
    brs = _section(md, "Return times")
    for r in s["brs"]:
        if r["max_s"] is not None:
            assert f"{r['max_s']:.3f}" in brs
    for e in s["brs_effects"]:
        assert f"{e['median_change_s']:+.4f} s ({e['median_change_pct']:+.1f} %)" in brs
        assert f"{e['n_faster']} faster, {e['n_slower']} slower" in brs
    maps = _section(md, "Grid BRS maps")
    edge = [r for r in s["brs_maps"] if r["exact_reaches_edge"] or r["thesis_reaches_edge"]]
    assert (f"{len(edge)} of {len(s['brs_maps'])} rows" in maps if edge
            else "No BRS(T) reaches the edge" in maps)
    tun = _section(md, "MC-parameter tuning")
    for b in s["tuning"]:
        assert f"{b['model']} {b['converged_settings']}/{b['settings']}" in tun


def test_report_sentences_follow_what_was_run(monkeypatch):
    """Sentences that claim something are rendered from the run (issue 27 item 15)."""
    from ocp.feedback import ExactLaw, ThesisLaw
    from reach import probabilistic
    from sysid import load_model
    from verification import study_brs_report as study_brs
    from verification import study_uncertain_report as uncertainty

    m = load_model("neutral")
    both = [ThesisLaw(m, 0.001), ExactLaw(m, 0.001, wraps=0), ExactLaw(m, 0.001, wraps=1)]
    assert "separate the two improvements" in study_brs._separation(both)
    assert study_brs._separation(both[1:]) == ""                 # no thesis law
    assert study_brs._separation(both[:2]) == ""                 # no flips
    assert "4.0 percentage points" in study_brs.rotor_state_sentence(0.04)
    assert "changes no verdict" in study_brs.rotor_state_sentence(0.0)
    assert uncertainty.levels_text() == "5, 50 and 95 %"
    monkeypatch.setattr(probabilistic, "LEVELS", (0.1, 0.9))
    assert uncertainty.levels_text() == "10 and 90 %"


def test_method_descriptions_come_from_the_parsed_names():
    from ocp.methods import parse_method

    d = parse_method("ms-rk4x4@sqp-osqp").describe()
    assert d == "multiple shooting, RK4 x 4 sub-steps, CasADi's SQP method (osqp)"
    assert parse_method("col-legendre2:free").describe() == \
        "Legendre collocation of degree 2, IPOPT, free grid"
