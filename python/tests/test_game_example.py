"""The README's game example (python/examples/game_example.py) runs as
printed, says what the README says it does, type-checks against the stubs
under mypy --strict, and is shown in the README verbatim."""

from __future__ import annotations

import pathlib
import re
import subprocess
import sys

from test_readme_example import run_mypy

EXAMPLE = pathlib.Path(__file__).resolve().parents[1] / "examples" / "game_example.py"


def test_the_game_example_runs_and_does_what_the_readme_says() -> None:
    out = subprocess.run([sys.executable, str(EXAMPLE)], capture_output=True, text=True, check=True).stdout
    lines = out.splitlines()
    # The crate lands on the floor (body 0), then enters and leaves the goal (body 2), in order.
    assert lines[0].startswith("begin 0-1 sensor=False"), out
    assert lines[1:3] == ["begin 2-1 sensor=True impulse=0.00", "end 2-1 sensor=True impulse=0.00"], out
    distance = float(re.search(r"ray hits body 1 at (\S+) m", out).group(1))  # type: ignore[union-attr]
    # 10 m/s against friction 0.6: v²/(2 μ g) = 8.5 m, the crate's near face then 8 m past x = -5 + 5.5.
    assert abs(distance - (5 + 8.5 - 0.5)) < 0.3, out
    assert "crate asleep: True" in out and "lidar: [5." in out
    ghost_y = float(re.search(r"ghost at y=(\S+)", out).group(1))  # type: ignore[union-attr]
    assert ghost_y < -10, "the ghost's mask leaves the floor out"


def test_the_game_example_type_checks(tmp_path: pathlib.Path) -> None:
    result = run_mypy(EXAMPLE, tmp_path / "cache")
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_readme_shows_the_game_example_verbatim() -> None:
    readme = (pathlib.Path(__file__).resolve().parents[2] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, flags=re.S)
    assert EXAMPLE.read_text() in blocks, "README.md's game example differs from python/examples/game_example.py"
