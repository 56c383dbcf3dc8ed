"""The README's Python example runs as printed, and type-checks against the
installed stubs under mypy --strict (and the stubs reject a wrong call)."""

from __future__ import annotations

import pathlib
import re
import subprocess
import sys

EXAMPLE = pathlib.Path(__file__).resolve().parents[1] / "examples" / "readme_example.py"


def run_mypy(path: pathlib.Path, cache: pathlib.Path) -> subprocess.CompletedProcess[str]:
    # Run from the file's folder so mypy resolves `tether` to the installed
    # package (stubs and py.typed), not the source tree.
    return subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--cache-dir", str(cache), str(path)],
        capture_output=True,
        text=True,
        cwd=path.parent,
    )


def test_the_example_is_fifteen_lines_at_most() -> None:
    assert len(EXAMPLE.read_text().splitlines()) <= 15


def test_the_example_runs_and_prints_resting_balls_and_a_taut_rope() -> None:
    out = subprocess.run([sys.executable, str(EXAMPLE)], capture_output=True, text=True, check=True).stdout
    ys = [float(y) for y in re.findall(r"y=(-?\d+\.\d+)", out)]
    assert len(ys) == 3
    # After two seconds the balls (radius 0.25) rest on the plane.
    assert all(abs(y - 0.25) < 0.01 for y in ys), out
    stretch = float(re.search(r"rope stretched (\S+) m", out).group(1))  # type: ignore[union-attr]
    assert stretch < 1e-3 * 1.5, out
    assert "positions array (6, 3)" in out


def test_the_example_type_checks(tmp_path: pathlib.Path) -> None:
    result = run_mypy(EXAMPLE, tmp_path / "cache")
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_stubs_catch_a_wrong_call(tmp_path: pathlib.Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text(
        "import tether\n"
        "w = tether.World()\n"
        "s = w.add_sphere(radius=0.5, position=(0, 1, 0))\n"
        "w.step(steps='many')\n"  # wrong type
        "w.add_sphere(0.5, (0, 1, 0))\n"  # position is keyword-only
        "x: int = s.position\n"  # a tuple of floats
    )
    result = run_mypy(bad, tmp_path / "cache")
    assert result.returncode != 0
    assert result.stdout.count("error:") == 3, result.stdout


def test_the_readme_shows_this_example_verbatim() -> None:
    readme = (pathlib.Path(__file__).resolve().parents[2] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, flags=re.S)
    assert EXAMPLE.read_text() in blocks, "README.md's Python example differs from python/examples/readme_example.py"
