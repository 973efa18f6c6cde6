"""The figures the docs quote next to a command (docs/scripts/doc_numbers.py): on their page as
recorded (fast, no JAX), and what the commands print now (slow: each command compiles)."""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "scripts"))
import doc_numbers  # noqa: E402


def test_every_recorded_figure_is_quoted_on_its_page():
    assert doc_numbers.check() == []


def test_a_figure_missing_from_its_page_is_reported():
    record = json.loads(doc_numbers.RECORD.read_text())
    record["fleet-swap8"]["cost"] = "| 99.99 |"
    assert doc_numbers.check(record) == ["fleet-swap8: docs/fleet.md does not quote cost = '| 99.99 |'"]


def test_gaps_are_written_as_the_pages_write_them():
    gap, share = doc_numbers._gap, doc_numbers._share
    got = [gap(0.00632), gap(0.049), gap(1.9e-5), gap(-3.5e-9), gap(float("inf"))]
    assert got == ["0.632%", "4.90%", "0.00190%", "-3.5e-9", "+inf"]
    assert [gap(2.01e-4, sign=True), gap(-2.3e-10, sign=True), gap(0.0)] == ["+0.0201%", "-2.3e-10", "0"]
    assert [share(1.0), share(0.989), share(0.995)] == ["100%", "98.9%", "99.5%"]


def test_timings_are_left_out_of_the_rerun_comparison():
    figures = {"ratio_avoided": "| avoided | 2.04 |", "needed": "17.4 % needed avoidance (174)"}
    assert doc_numbers.comparable("replan-montecarlo", figures) == {"needed": "17.4 % needed avoidance (174)"}
    assert doc_numbers.comparable("fleet-swap8", figures) == figures


def test_a_rerun_with_other_timings_matches(monkeypatch, capsys):
    """``--run`` on another machine: new timings, same figures; the page still quotes the
    recorded timings, so nothing is reported (and nothing written)."""
    recorded = json.loads(doc_numbers.RECORD.read_text())["replan-montecarlo"]
    fresh = {**recorded, "ratio_avoided": "| avoided | 9.99 |"}
    monkeypatch.setattr(doc_numbers, "run", lambda name: dict(fresh))
    monkeypatch.setattr(doc_numbers.RECORD.__class__, "write_text", lambda *a, **k: pytest.fail("wrote"))
    assert doc_numbers.main(["--run", "replan-montecarlo"]) == 0
    assert "all figures match" in capsys.readouterr().out
    fresh["needed"] = "99.9 % needed avoidance (999)"  # a figure that is not a timing
    assert doc_numbers.main(["--run", "replan-montecarlo"]) == 1


def test_a_file_the_page_names_is_written_to_the_run_directory(monkeypatch):
    seen = {}

    def fake_run(argv, **kw):  # the command as run: the page's file name replaced by one in DIR
        seen["argv"] = argv
        return type("Done", (), {"returncode": 0, "stderr": ""})()

    monkeypatch.setattr(doc_numbers.subprocess, "run", fake_run)
    page, command, _ = doc_numbers.CHECKS["baselines"]
    monkeypatch.setitem(doc_numbers.CHECKS, "baselines", (page, command, lambda out: {"dir": out}))
    out = doc_numbers.run("baselines")["dir"]
    argv = seen["argv"]
    assert argv[argv.index("--detail-json") + 1] == str(out / "baselines.json")
    assert argv.count("--detail-json") == 1 and "baselines.json" not in argv


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(doc_numbers.CHECKS))
def test_the_command_prints_the_recorded_figures(name):
    recorded = json.loads(doc_numbers.RECORD.read_text())[name]
    assert doc_numbers.comparable(name, doc_numbers.run(name)) == doc_numbers.comparable(name, recorded)
