"""python/examples/ray_sweep.py (issue 11): a small sweep on a local Ray
(ray.init(num_cpus=2)) writes the CSV and the heat map, and each row is bit
for bit what the same pile gives stepped here, without Ray: the Worlds
travelled by pickle. Skipped without ray, unless TETHER_REQUIRE_EXTRAS=1."""

from __future__ import annotations

import csv
import importlib.util
import os
import pathlib
import subprocess
import sys

import pytest

if os.environ.get("TETHER_REQUIRE_EXTRAS") != "1":
    pytest.importorskip("ray")
    pytest.importorskip("matplotlib")

SCRIPT = pathlib.Path(__file__).resolve().parents[1] / "examples" / "ray_sweep.py"


def test_a_small_sweep_runs_on_local_ray(tmp_path: pathlib.Path) -> None:
    cmd = [sys.executable, str(SCRIPT), "--frictions", "0,1", "--restitutions", "0,0.7", "--seconds", "2",
           "--bodies", "12", "--out", str(tmp_path)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "4 piles of 12 boxes" in done.stdout
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert [(float(r["friction"]), float(r["restitution"])) for r in rows] == [(0.0, 0.0), (1.0, 0.0), (0.0, 0.7), (1.0, 0.7)]
    png = (tmp_path / "sweep.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000

    spec = importlib.util.spec_from_file_location("ray_sweep", SCRIPT)
    assert spec and spec.loader
    sweep = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(sweep)
    for r in rows:
        here = sweep.simulate(sweep.pile(float(r["friction"]), float(r["restitution"]), bodies=12), 2.0)
        for key, value in here.items():
            assert float(r[key]) == value, (r, key)
    by = {(float(r["friction"]), float(r["restitution"])): r for r in rows}
    # Bouncier piles rebound faster; more friction spreads them less.
    assert float(by[1.0, 0.7]["max_rebound_speed_m_s"]) > float(by[1.0, 0.0]["max_rebound_speed_m_s"])
    assert float(by[1.0, 0.0]["spread_m"]) < float(by[0.0, 0.0]["spread_m"])
