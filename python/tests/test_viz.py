"""tether.viz (issue 11): Recorder frames and measures, the self-contained
HTML replay (opened in headless Chromium, its screenshot's pixels checked),
and Recorder.plot.

The README's screenshot is made by this file's code:

    python python/tests/test_viz.py docs/replay.png
"""

from __future__ import annotations

import os
import pathlib
import re
import shutil
import struct
import subprocess
import sys
import zlib

import numpy as np
import pytest

import tether
from tether.viz import Recorder, convex_hull_faces, heightfield_mesh

REQUIRE = os.environ.get("TETHER_REQUIRE_EXTRAS") == "1"


def chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    if REQUIRE:
        pytest.fail("TETHER_REQUIRE_EXTRAS=1 but no chromium on PATH (apt-get install -y chromium)")
    pytest.skip("no headless Chromium (apt-get install -y chromium)")


def showcase() -> tether.World:
    """Every shape: the scene of the README's screenshot."""
    w = tether.World()
    w.add_plane(normal=(0, 1, 0))
    w.add_sphere(radius=0.4, position=(-1.3, 1.2, 0.2))
    w.add_box(half_extents=(0.4, 0.3, 0.5), position=(0, 2.0, 0), rotation=(0.2, 0.3, 0.1, 1))
    w.add_capsule(radius=0.25, half_height=0.4, position=(1.3, 1.5, 0), rotation=(0, 0, 0.5, 1))
    w.add_convex_hull([(0, 0, 0), (0.7, 0, 0), (0, 0.7, 0), (0, 0, 0.7), (0.45, 0.45, 0.45)], position=(-0.3, 1.0, 1.3))
    for i in range(4):
        w.add_box(half_extents=(0.2, 0.2, 0.2), position=(1.2, 0.2 + 0.41 * i, -1.3))
    pivot = w.add_sphere(radius=0.06, position=(-1.2, 2.6, -1.2), fixed=True)
    bob = w.add_sphere(radius=0.18, position=(-0.2, 2.6, -1.2))
    w.add_distance_constraint(pivot, bob)
    return w


def screenshot(html: pathlib.Path, png: pathlib.Path, *, frame: int, size: tuple[int, int] = (900, 560)) -> None:
    """Opens the replay in headless Chromium, paused at `frame`, and saves a screenshot."""
    cmd = [
        chromium(),
        "--headless",
        "--no-sandbox",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--hide-scrollbars",
        f"--window-size={size[0]},{size[1]}",
        "--virtual-time-budget=4000",
        f"--screenshot={png}",
        f"{html.resolve().as_uri()}#frame={frame}",
    ]
    subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    assert png.exists() and png.stat().st_size > 1000


def dump_dom(html: pathlib.Path, frame: int) -> str:
    cmd = [chromium(), "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
           "--virtual-time-budget=4000", "--dump-dom", f"{html.resolve().as_uri()}#frame={frame}"]
    return subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=120).stdout


def read_png(path: pathlib.Path) -> np.ndarray:
    """Decodes an 8-bit, non-interlaced RGB or RGBA PNG (what Chromium writes) to (h, w, 3) uint8."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    assert header is not None
    w, h, depth, color, _, _, interlace = header
    assert depth == 8 and interlace == 0 and color in (2, 6), header
    bpp = 3 if color == 2 else 4
    raw = zlib.decompress(idat)
    stride = w * bpp
    out = bytearray(h * stride)
    prev = bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1 : (y + 1) * (stride + 1)])
        if f == 1:
            for i in range(bpp, stride):
                line[i] = (line[i] + line[i - bpp]) & 255
        elif f == 2:
            line = bytearray((a + b) & 255 for a, b in zip(line, prev))
        elif f == 3:
            for i in range(stride):
                left = line[i - bpp] if i >= bpp else 0
                line[i] = (line[i] + ((left + prev[i]) >> 1)) & 255
        elif f == 4:
            for i in range(stride):
                a = line[i - bpp] if i >= bpp else 0
                b = prev[i]
                c = prev[i - bpp] if i >= bpp else 0
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        out[y * stride : (y + 1) * stride] = line
        prev = line
    return np.frombuffer(bytes(out), dtype=np.uint8).reshape(h, w, bpp)[:, :, :3]


def coloured(img: np.ndarray) -> np.ndarray:
    """Where the image shows a body: the background, the plane and fixed
    bodies are grey; moving bodies are drawn in saturated colours."""
    f = img.astype(np.float64) / 255
    return (f.max(axis=2) - f.min(axis=2)) > 0.2


def test_tether_viz_loads_on_first_use() -> None:
    code = "import sys, tether; assert 'tether.viz' not in sys.modules; tether.viz.Recorder; print('ok')"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout == "ok\n"


def test_capture_and_record_take_frames_at_the_steps_asked() -> None:
    w = showcase()
    rec = Recorder(w)
    assert len(rec) == 0 and "0 frames" in repr(rec)
    first = rec.capture()
    assert first.time == 0 and first.positions.shape == (len(w.bodies()), 3) and first.rotations.shape[1] == 4
    rec.record(steps=10, every=3)  # after steps 3, 6, 9 and 10
    assert len(rec) == 5
    np.testing.assert_allclose(rec.times, np.array([0, 3, 6, 9, 10]) * w.dt, rtol=1e-6)
    assert w.time == pytest.approx(10 * w.dt)
    fresh = Recorder(showcase())
    fresh.record(steps=4)  # the first frame is taken before stepping
    assert len(fresh) == 5 and fresh.times[0] == 0


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(TypeError, match="world"):
        Recorder("a world")  # type: ignore[arg-type]
    rec = Recorder(showcase())
    cases = [({"steps": -1}, ValueError, "steps"), ({"steps": 2.5}, TypeError, "steps"), ({"steps": 3, "every": 0}, ValueError, "every")]
    for kwargs, exc, name in cases:
        with pytest.raises(exc, match=f"^{name}"):
            rec.record(**kwargs)  # type: ignore[arg-type]
    assert len(rec) == 0
    with pytest.raises(ValueError, match="name"):
        rec.series("speed")


def test_bodies_added_and_removed_while_recording_come_and_go() -> None:
    w = tether.World()
    w.add_plane(normal=(0, 1, 0))
    a = w.add_sphere(radius=0.2, position=(0, 1, 0))
    rec = Recorder(w)
    rec.record(steps=2)
    b = w.add_box(half_extents=(0.1, 0.1, 0.1), position=(1, 1, 0))
    rec.record(steps=2)
    w.remove_body(a)
    rec.record(steps=2)
    assert [len(f.ids) for f in rec.frames] == [2, 2, 2, 3, 3, 2, 2]
    assert set(rec.bodies) == {0, a.id, b.id}
    page = rec._scene()
    assert len(page["layouts"]) == 3


def test_energy_is_kinetic_plus_potential_and_conserved_in_free_flight() -> None:
    w = tether.World(gravity=(0, -9.81, 0))
    ball = w.add_sphere(radius=0.5, position=(0, 10, 0), velocity=(1, 0, 0), mass=2.0)
    box = w.add_box(half_extents=(0.1, 0.2, 0.3), position=(5, 10, 0), angular_velocity=(1, 2, 3), mass=3.0)
    rec = Recorder(w)
    rec.record(steps=60)
    f0 = rec.frames[0]
    i_box = 3.0 / 12 * np.array([0.4**2 + 0.6**2, 0.2**2 + 0.6**2, 0.2**2 + 0.4**2])
    assert f0.kinetic_energy == pytest.approx(0.5 * 2.0 * 1.0 + 0.5 * (i_box * [1, 4, 9]).sum(), rel=1e-6)
    assert f0.potential_energy == pytest.approx((2.0 + 3.0) * 9.81 * 10, rel=1e-6)
    e = rec.series("energy")
    # Semi-implicit Euler loses m g² h² / 2 per substep in free fall: 1.0 J here (0.2%).
    h = w.dt / w.config["substeps"]
    assert np.ptp(e) == pytest.approx(5.0 * 9.81**2 * h**2 / 2 * 240, rel=0.05)
    assert rec.series("kinetic_energy")[-1] > rec.series("kinetic_energy")[0]
    assert ball.position[1] < 10 and box.position[1] < 10


def test_penetration_and_joint_error_follow_the_world() -> None:
    rec = Recorder(showcase())
    rec.record(steps=90, every=3)
    assert rec.frames[-1].anchors.shape == (1, 6)  # the pendulum's rope, drawn as a line
    a = rec.frames[-1].anchors[0]
    assert np.linalg.norm(a[3:] - a[:3]) == pytest.approx(1.0, abs=0.01)
    pen, err = rec.series("penetration"), rec.series("joint_error")
    assert pen[0] == 0 and pen.max() > 0  # bodies land
    assert pen.max() < 0.05 and err.max() < 0.01


def test_convex_hull_faces_wind_outwards_and_skip_inner_points() -> None:
    cube = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    pts = np.vstack([cube, [[0.5, 0.5, 0.5], [0.2, 0.7, 0.4]]])
    faces = convex_hull_faces(pts)
    assert len(faces) == 12 and all(8 not in f and 9 not in f for f in faces)
    centre = cube.mean(axis=0)
    for a, b, c in faces:
        n = np.cross(pts[b] - pts[a], pts[c] - pts[a])
        assert n @ (pts[a] - centre) > 0
    with pytest.raises(ValueError, match="points"):
        convex_hull_faces([(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)])
    # Random clouds: a closed surface (V - E + F = 2) with every point inside or on it.
    rng = np.random.default_rng(7)
    for n in (5, 20, 80):
        cloud = rng.normal(size=(n, 3))
        faces = convex_hull_faces(cloud)
        edges = {tuple(sorted((f[k], f[(k + 1) % 3]))) for f in faces for k in range(3)}
        vertices = {v for f in faces for v in f}
        assert len(vertices) - len(edges) + len(faces) == 2
        for a, b, c in faces:
            nrm = np.cross(cloud[b] - cloud[a], cloud[c] - cloud[a])
            assert ((cloud - cloud[a]) @ nrm <= 1e-9 * np.linalg.norm(nrm)).all()


def test_the_html_is_one_self_contained_file(tmp_path: pathlib.Path) -> None:
    rec = Recorder(showcase())
    rec.record(steps=20, every=5)
    path = rec.save_html(tmp_path / "replay.html", title="a <test>")
    text = path.read_text()
    assert "<script src" not in text and "<link" not in text
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", text), "the page loads something from the network"
    assert "fetch(" not in text and "XMLHttpRequest" not in text and "import(" not in text
    assert "a &lt;test&gt;" in text
    for shape in ("sphere", "box", "capsule", "convex_hull", "plane"):
        assert f'"shape":"{shape}"' in text
    assert 'id="play"' in text and 'id="slider"' in text and "pointermove" in text and "wheel" in text


def test_the_replay_draws_the_bodies_in_headless_chromium(tmp_path: pathlib.Path) -> None:
    rec = Recorder(showcase())
    rec.record(steps=90, every=3)
    html = rec.save_html(tmp_path / "replay.html")
    png = tmp_path / "replay.png"
    screenshot(html, png, frame=20)
    img = read_png(png)
    bodies = coloured(img[: img.shape[0] - 50])  # above the control bar
    assert bodies.mean() > 0.01, f"only {bodies.mean():.4%} of the pixels show moving bodies"
    # The palette's hues all appear: orange sphere, blue box, yellow capsule, green hull.
    f = img[: img.shape[0] - 50].astype(int)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    hues = {
        "orange": (r > g + 60) & (r > b + 60),
        "blue": (b > r + 60) & (b > g + 10),
        "yellow": (r > b + 80) & (g > b + 80),
        "green": (g > r + 40) & (g > b + 40),
    }
    for name, mask in hues.items():
        assert mask.sum() > 200, f"no {name} body in the screenshot"
    # The same page with no moving bodies shows none of those pixels.
    empty = tether.World()
    empty.add_plane(normal=(0, 1, 0))
    empty.add_box(half_extents=(0.5, 0.5, 0.5), position=(0, 0.5, 0), fixed=True)
    html2 = Recorder(empty).save_html(tmp_path / "empty.html")
    screenshot(html2, tmp_path / "empty.png", frame=0)
    assert coloured(read_png(tmp_path / "empty.png")[:-50]).mean() < 0.001
    # The page ran: paused at frame 20, the clock says so.
    dom = dump_dom(html, frame=20)
    clock = re.search(r'<span id="clock">([^<]*)</span>', dom)
    assert clock, "no clock in the dumped page"
    assert re.fullmatch(r"t = 1\.000 s\s+21 / 31", clock.group(1)), clock.group(1)


def terrain_world(*, kinematic_mesh: bool = True, heightfield: bool = True) -> tether.World:
    """A heightfield hill and a mesh ramp (kinematic: drawn in colour), balls on them."""
    w = tether.World()
    if heightfield:
        x = np.linspace(-1, 1, 9)
        hill = 0.8 * np.exp(-3 * (x[None, :] ** 2 + x[:, None] ** 2))
        w.add_heightfield(hill, (4, 1, 4), position=(-1.5, 0, 0))
    if kinematic_mesh:
        ramp = [(0, 0, -1), (0, 0, 1), (2, 1, 1), (2, 1, -1)]
        w.add_mesh(ramp, [(0, 1, 2), (0, 2, 3)], position=(0.5, 0, 0), kinematic=True)
    w.add_sphere(radius=0.1, position=(-1.5, 1.2, 0.1))
    return w


def test_heightfield_mesh_is_the_grid_tether_collides_with() -> None:
    heights = np.array([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]])
    vertices, faces = heightfield_mesh(heights, (4, 0.5, 2))
    # Grid point [i, j] at x = (j / (cols - 1) - 1/2) sx, z = (i / (rows - 1) - 1/2) sz.
    np.testing.assert_allclose(vertices[1], (0, 0.5, -1))
    np.testing.assert_allclose(vertices[5], (2, 2.5, 1))
    assert faces.shape == (4, 3)
    for a, b, c in faces:
        assert np.cross(vertices[b] - vertices[a], vertices[c] - vertices[a])[1] > 0, "wound counter-clockwise from above"
    # A ball dropped on cell (0, 0)'s first triangle rolls down it touching
    # the plane of that triangle as drawn.
    w = tether.World()
    w.add_heightfield(heights, (4, 0.5, 2))
    ball = w.add_sphere(radius=0.05, position=(-1.5, 0.8, -0.6))
    w.step(steps=24)
    assert len(w.contacts()) == 1
    a, b, c = vertices[faces[0]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n)
    assert (np.asarray(ball.position) - a) @ n == pytest.approx(0.05, abs=2e-3)


def test_meshes_and_heightfields_are_in_the_replay_and_drawn(tmp_path: pathlib.Path) -> None:
    rec = Recorder(terrain_world())
    rec.record(steps=10, every=5)
    scene = rec._scene()
    field, ramp = scene["bodies"]["0"], scene["bodies"]["1"]
    assert (field["shape"], ramp["shape"]) == ("heightfield", "mesh")
    assert len(field["faces"]) == 2 * 8 * 8 and len(field["vertices"]) == 81
    assert ramp["faces"] == [[0, 1, 2], [0, 2, 3]] and len(ramp["vertices"]) == 4
    html = rec.save_html(tmp_path / "terrain.html")
    text = html.read_text()
    assert '"shape":"mesh"' in text and '"shape":"heightfield"' in text
    # Drawn: the kinematic ramp in colour, the grey hill changes the picture.
    screenshot(html, tmp_path / "terrain.png", frame=0)
    img = read_png(tmp_path / "terrain.png")[:-50]
    assert coloured(img).mean() > 0.004, f"the ramp covers only {coloured(img).mean():.2%} of the picture"
    alone = Recorder(terrain_world(kinematic_mesh=False))
    bare = Recorder(terrain_world(kinematic_mesh=False, heightfield=False))
    for r, name in ((alone, "hill"), (bare, "bare")):
        r.capture()
        screenshot(r.save_html(tmp_path / f"{name}.html"), tmp_path / f"{name}.png", frame=0)
    hill, nothing = (read_png(tmp_path / f"{n}.png")[:-50].astype(int) for n in ("hill", "bare"))
    assert (np.abs(hill - nothing).max(axis=2) > 30).mean() > 0.02, "the heightfield is not drawn"


def test_plot_draws_the_measures(tmp_path: pathlib.Path) -> None:
    if not REQUIRE:
        pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    rec = Recorder(showcase())
    rec.record(steps=30, every=3)
    fig = rec.plot(path=tmp_path / "plot.png")
    assert len(fig.axes) == 3 and (tmp_path / "plot.png").stat().st_size > 5000
    fig = rec.plot("penetration")
    assert len(fig.axes) == 1 and fig.axes[0].lines[0].get_xdata().shape == (11,)
    with pytest.raises(ValueError, match="quantities"):
        rec.plot(["speed"])


if __name__ == "__main__":
    # The README's screenshot, made by the code the test runs.
    out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "replay.png")
    rec = Recorder(showcase())
    rec.record(steps=90, every=3)
    html = rec.save_html(out.with_suffix(".html"), title="tether replay: python/tests/test_viz.py")
    screenshot(html, out, frame=20)
    html.unlink()
    print(f"wrote {out}")
