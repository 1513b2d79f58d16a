"""experiments.docs_tables: a block of the docs against a fresh table, within its spread."""

from __future__ import annotations

import experiments.docs_tables as dt


def test_compare_within_and_beyond_the_spread():
    old = "| m | IoU | FPR |\n|---|---:|---:|\n| ours | **80.8** | 0.8 |\n"
    assert dt.compare("main", old, old.replace("80.8", "81.3"), 1.0) == []
    moved = dt.compare("main", old, old.replace("80.8", "82.0"), 1.0)
    assert moved == ["main: number 1: docs 80.8, fresh 82 (spread 1)"]
    assert "numbers" in dt.compare("main", old, "| m |\n", 1.0)[0]


def test_check_and_write_a_docs_file(tmp_path, monkeypatch, capsys):
    doc = tmp_path / "results.md"
    doc.write_text("before\n<!-- docs_tables:main spread=0.5 -->\n| a | 1.0 |\n<!-- /docs_tables:main -->\nafter\n")
    monkeypatch.setattr(dt, "DOCS", [doc])
    monkeypatch.setattr(dt, "REPO", tmp_path)
    monkeypatch.setattr(dt, "MAKERS", {"main": lambda cache: "| a | 2.0 |\n"})
    assert dt.main(["--check"]) == 1
    assert "results.md: main: number 1: docs 1, fresh 2 (spread 0.5)" in capsys.readouterr().out
    assert dt.main(["--write"]) == 0
    assert "| a | 2.0 |" in doc.read_text() and doc.read_text().startswith("before\n<!-- docs_tables:main spread=0.5 -->")
    assert dt.main(["--check"]) == 0
    assert dt.main(["--check", "--only", "nope"]) == 1
