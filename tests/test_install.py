"""``pip install -e .`` into an environment that already holds another torch keeps it (issue 24):
trav declares ranges; the exact, known-good set is CI's own (``.ci/constraints.txt``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

REPO = Path(__file__).resolve().parents[1]


def _fake_dist(site: Path, name: str, version: str) -> None:
    """An installed distribution as pip sees it: a dist-info with METADATA (no code)."""
    d = site / f"{name}-{version}.dist-info"
    d.mkdir(parents=True)
    (d / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    (d / "INSTALLER").write_text("pip\n")
    (d / "RECORD").write_text("")


def test_torch_is_declared_as_a_range():
    deps = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    pins = [d for d in deps if d.split(">")[0].split("=")[0].split("<")[0].strip() in ("torch", "torchvision")]
    assert len(pins) == 2 and not any("==" in d for d in pins), pins
    cons = (REPO / ".ci" / "constraints.txt").read_text()
    assert "\ntorch==" in cons and "\ntorchvision==" in cons  # CI's exact pair lives there


def test_pip_keeps_an_installed_older_torch(tmp_path: Path):
    """A venv that sees this environment's packages, with a (fake) torch 2.5.0 and torchvision
    0.20.0 installed over them, as on a robot with its own CUDA build: pip's resolver, offline,
    would install trav alone and keep both."""
    pip_version = tuple(int(x) for x in __import__("pip").__version__.split(".")[:2])
    if pip_version < (22, 3):
        pytest.skip("pip --python needs pip 22.3 or newer")
    venv = tmp_path / "robot"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               check=True, capture_output=True, text=True).stdout.strip())
    _fake_dist(site, "torch", "2.5.0")
    _fake_dist(site, "torchvision", "0.20.0")
    report = tmp_path / "report.json"
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--dry-run", "--no-index",
                        "--no-build-isolation", "--report", str(report), "-e", str(REPO)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    names = [i["metadata"]["name"] for i in json.loads(report.read_text())["install"]]
    assert names == ["trav"], names
