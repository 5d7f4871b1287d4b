import base64
import io
import json
import re
import shutil
import subprocess
from html.parser import HTMLParser

import matplotlib.image as mpimg
import pytest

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
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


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
    keys = {"model", "actuator", "T_s", "area_rad2_s", "area_deg2_s", "theta_min_deg",
            "theta_max_deg", "q_min_deg_s", "q_max_deg_s", "centroid_deg"}
    assert len(s["frs"]) == 4 and all(set(r) == keys for r in s["frs"])
    for part in ("windows", "tuning", "brs", "brs_maps", "ocp", "verification"):
        assert s[part]
    assert {r["law"] for r in s["brs"]} == {"thesis", "optimal"}
    for name in ("frs", "windows", "tuning_best", "brs_return_times", "ocp_rows"):
        assert (out / "tables" / f"{name}.csv").read_text().count("\n") >= 2
    check_html(out / "report.html")
    md = (out / "report.md").read_text()
    assert "thesis" in md and "![" in md
    for ref in re.findall(r"\]\((figures/[^)]+)\)", md):
        assert (out / ref).exists()


def test_study_rerun_reuses_and_resumes(small_study, capsys):
    cfg, out = small_study
    assert main(["study", "--out", str(out), "--config", str(cfg), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert set(s["reused_parts"]) == {"frs", "windows", "tuning", "brs", "brs_maps", "ocp",
                                      "verification"}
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
