"""docs/screenshots.py: the headless-Chromium command it builds, the pages it shoots (a run's
report.html, a study's report.md rendered, a section by anchor) and, where Debian's chromium is
installed, a real screenshot (docs/guide/report.md)."""
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from dfwopt.core.document import Doc

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def shots():
    spec = importlib.util.spec_from_file_location("screenshots", ROOT / "docs" / "screenshots.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _report(d: Path) -> Path:
    doc = Doc("a report")
    doc.p("Status: ok")
    doc.h("Summary", anchor="summary")
    doc.p("See [the appendix](#appendix).")
    with doc.appendix():
        doc.h("Appendix", anchor="appendix")
        doc.table(["a", "b"], [[1.0, "x"]])
    d.mkdir(parents=True, exist_ok=True)
    (d / "report.html").write_text(doc.to_html())
    return d


def test_command_line(shots, tmp_path):
    cmd = shots.screenshot_command("/usr/bin/chromium", "file:///r/report.html",
                                   tmp_path / "s.png", width=1000, height=1500)
    assert cmd[0] == "/usr/bin/chromium" and cmd[-1] == "file:///r/report.html"
    assert {"--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
            "--window-size=1000,1500", f"--screenshot={tmp_path / 's.png'}"} <= set(cmd)
    assert f"--user-data-dir={tmp_path / '.chromium-profile'}" in cmd


def test_finding_chromium(shots, tmp_path):
    fake = tmp_path / "my-chromium"
    fake.write_text("#!/bin/sh\n")
    fake.chmod(0o755)
    assert shots.find_chromium({"DFWOPT_CHROMIUM": str(fake)}) == str(fake)
    assert shots.find_chromium({"DFWOPT_CHROMIUM": str(tmp_path / "none")}) is None


def test_pages_shot_and_the_section_copy(shots, tmp_path):
    run = _report(tmp_path / "run1")
    html = shots.report_html(run)
    assert html == (run / "report.html").resolve()
    assert shots.anchors_of(html) == {"summary", "appendix"}
    got = shots.shots(html, tmp_path / "out", anchors=("appendix", "no-such"), name="run1")
    assert [(a, p.name) for _, a, p in got] == [(None, "run1.png"),
                                               ("appendix", "run1-appendix.png")]
    copy = shots.from_anchor(html, "appendix", tmp_path / "c.html").read_text()
    assert "body>*:not(#appendix):not(#appendix~*){display:none}" in copy
    assert copy.count("<style>") == 2 and copy.index("display:none") < copy.index("</head>")
    with pytest.raises(FileNotFoundError, match="no report.html or report.md"):
        shots.report_html(tmp_path / "empty")


def test_a_studys_markdown_is_rendered_with_its_figures(shots, tmp_path):
    d = tmp_path / "study"
    d.mkdir()
    (d / "report.md").write_text("# Study\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n![fig](f.png)\n")
    html = shots.report_html(d, tmp_path / "out")
    text = html.read_text()
    assert html.parent == (tmp_path / "out").resolve()
    assert "<table>" in text and '<img src="f.png"' in text
    assert f"<base href='{d.resolve().as_uri()}/'>" in text


def test_without_chromium_it_skips_and_says_why(shots, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(shots, "find_chromium", lambda env=None: None)
    assert shots.main([str(_report(tmp_path / "r"))]) == 0
    assert "skipped: no Chromium found" in capsys.readouterr().err


def test_a_real_screenshot(shots, tmp_path):
    if shots.find_chromium() is None:
        pytest.skip("no Chromium installed (apt-get install chromium)")
    run = _report(tmp_path / "run")
    r = subprocess.run([sys.executable, str(ROOT / "docs" / "screenshots.py"), str(run),
                        "--out", str(tmp_path / "shots"), "--width", "800", "--height", "600"],
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr
    for name in ("run.png", "run-appendix.png"):
        png = (tmp_path / "shots" / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n"
        assert int.from_bytes(png[16:20], "big") == 800      # the window's width
