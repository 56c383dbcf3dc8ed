"""Record a simulation and see it: a replay in the browser, plots over time.

    import tether
    from tether.viz import Recorder

    w = tether.World()
    w.add_plane(normal=(0, 1, 0))
    w.add_box(half_extents=(0.5, 0.5, 0.5), position=(0, 2, 0))
    rec = Recorder(w)
    rec.record(steps=240, every=2)   # steps the World, capturing every 2nd step
    rec.save_html("replay.html")     # one file: open it in any browser, offline
    rec.plot("energy")               # needs matplotlib (the `plot` extra)

`save_html` writes one self-contained file: its JavaScript (a small WebGL
renderer written for it, no library) and the recording are inlined, and it
loads nothing from the network. Every body is drawn with its true shape
(sphere, box, capsule, convex hull, plane, triangle mesh, heightfield),
constraints as lines between
their anchors, and the page has an orbit camera
(drag to turn, right-drag or shift-drag to pan, wheel to zoom), play and
pause (button or space bar), a time slider and a speed control. The address
may end in `#frame=N` to open paused at frame N.

Only numpy is needed to record and to save; matplotlib only for `plot`.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import json
import math
import pathlib
from typing import Any, Iterable, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

import tether

__all__ = ["Frame", "Recorder", "convex_hull_faces", "heightfield_mesh", "QUANTITIES"]

#: What `Recorder.series` and `Recorder.plot` know, with their units.
QUANTITIES = {
    "energy": "J",
    "kinetic_energy": "J",
    "potential_energy": "J",
    "penetration": "m",
    "joint_error": "m",
}


@dataclasses.dataclass(frozen=True)
class Frame:
    """One captured moment: the World's time, the ids of its bodies, their
    positions (N, 3) and rotations (N, 4, x y z w), each constraint's two
    anchors in world coordinates (M, 6), and the measures `Recorder.series`
    reports."""

    time: float
    ids: tuple[int, ...]
    positions: npt.NDArray[np.float64]
    rotations: npt.NDArray[np.float64]
    anchors: npt.NDArray[np.float64]
    kinetic_energy: float
    potential_energy: float
    penetration: float
    joint_error: float


def _rotate(q: npt.NDArray[np.float64], v: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Rotates vectors v (N, 3) by unit quaternions q (N, 4, x y z w)."""
    u, w = q[:, :3], q[:, 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def convex_hull_faces(points: Union[Sequence[Sequence[float]], npt.NDArray[Any]]) -> list[tuple[int, int, int]]:
    """The triangles of the convex hull of points (N, 3), as index triples
    wound counter-clockwise seen from outside. Incremental construction;
    points inside the hull or on it are left out. Raises ValueError if the
    points are all in one plane."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 4:
        raise ValueError("points: expected at least 4 points of shape (N, 3)")
    scale = float(np.abs(p - p.mean(axis=0)).max()) or 1.0
    eps = 1e-9 * scale
    # A first tetrahedron of four points far from each other's line and plane.
    i0 = int(np.argmin(p[:, 0]))
    i1 = int(np.argmax(np.linalg.norm(p - p[i0], axis=1)))
    line = p[i1] - p[i0]
    d = np.linalg.norm(np.cross(p - p[i0], line), axis=1)
    i2 = int(np.argmax(d))
    normal = np.cross(p[i1] - p[i0], p[i2] - p[i0])
    h = (p - p[i0]) @ normal
    i3 = int(np.argmax(np.abs(h)))
    if d[i2] <= eps * np.linalg.norm(line) or abs(h[i3]) <= eps * np.linalg.norm(normal):
        raise ValueError("points: they lie in one plane (or on one line); a hull needs volume")
    faces: list[tuple[int, int, int]] = []

    def add(a: int, b: int, c: int) -> None:
        faces.append((a, b, c))

    if h[i3] > 0:  # i3 above the plane (i0, i1, i2): wind that face the other way
        first = [(i0, i2, i1), (i0, i1, i3), (i1, i2, i3), (i2, i0, i3)]
    else:
        first = [(i0, i1, i2), (i0, i3, i1), (i1, i3, i2), (i2, i3, i0)]
    for f in first:
        add(*f)

    def outward(f: tuple[int, int, int]) -> tuple[npt.NDArray[np.float64], float]:
        a, b, c = p[f[0]], p[f[1]], p[f[2]]
        n = np.cross(b - a, c - a)
        return n, float(n @ a)

    for i in range(len(p)):
        if i in (i0, i1, i2, i3):
            continue
        visible = []
        for f in faces:
            n, off = outward(f)
            if n @ p[i] - off > eps * np.linalg.norm(n):
                visible.append(f)
        if not visible:
            continue
        edges = {(f[k], f[(k + 1) % 3]) for f in visible for k in range(3)}
        horizon = [e for e in edges if (e[1], e[0]) not in edges]
        gone = set(visible)
        faces = [f for f in faces if f not in gone]
        for a, b in horizon:
            add(a, b, i)
    # Each new face joins a horizon edge to a point beyond it, keeping the
    # edge's direction, so every face stays wound outwards (the test checks).
    return faces


def heightfield_mesh(
    heights: Union[Sequence[Sequence[float]], npt.NDArray[Any]], scale: Sequence[float]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """The triangles tether collides with for a heightfield: (vertices (rows·cols,
    3) in the body frame, triangles (2·(rows − 1)·(cols − 1), 3) of indices into
    them, wound counter-clockwise seen from above). Grid point [i, j] is at
    x = (j / (cols − 1) − ½)·sx, z = (i / (rows − 1) − ½)·sz, y = heights[i, j]·sy,
    and each cell is split along the diagonal from [i + 1, j] to [i, j + 1]."""
    h = np.asarray(heights, dtype=np.float64)
    rows, cols = h.shape
    sx, sy, sz = (float(c) for c in scale)
    x = (np.arange(cols) / (cols - 1) - 0.5) * sx
    z = (np.arange(rows) / (rows - 1) - 0.5) * sz
    xx, zz = np.meshgrid(x, z)
    vertices = np.stack([xx.ravel(), (h * sy).ravel(), zz.ravel()], axis=1)
    i, j = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    p00, p10, p01, p11 = (i * cols + j), ((i + 1) * cols + j), (i * cols + j + 1), ((i + 1) * cols + j + 1)
    first = np.stack([p00, p10, p01], axis=-1).reshape(-1, 3)
    second = np.stack([p10, p11, p01], axis=-1).reshape(-1, 3)
    return vertices, np.concatenate([first, second]).astype(np.int64)


def _json_geometry(geometry: dict[str, Any]) -> dict[str, Any]:
    """A Body's geometry with tuples and arrays as lists (JSON's arrays)."""
    return {k: (v.tolist() if isinstance(v, np.ndarray) else list(v) if isinstance(v, tuple) else v) for k, v in geometry.items()}


def _inertia_body(shape: str, g: dict[str, Any], mass: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(principal moments diagonal in the body frame about the centre of
    mass, centre of mass in the body frame) of a uniform solid."""
    if shape == "sphere":
        r = g["radius"]
        return np.full(3, 0.4 * mass * r * r), np.zeros(3)
    if shape == "box":
        x, y, z = (2 * np.asarray(g["half_extents"])) ** 2
        return mass / 12 * np.array([y + z, x + z, x + y]), np.zeros(3)
    if shape == "capsule":
        r, hh = g["radius"], g["half_height"]
        vc, vs = math.pi * r * r * 2 * hh, 4 / 3 * math.pi * r**3
        mc, ms = mass * vc / (vc + vs), mass * vs / (vc + vs)
        # Cylinder along y, plus two hemispheres whose centres of mass sit 3r/8 past its ends.
        iy = mc * r * r / 2 + ms * 0.4 * r * r
        ix = mc * (3 * r * r + (2 * hh) ** 2) / 12 + ms * (0.4 * r * r + hh * hh + 0.75 * hh * r)
        return np.array([ix, iy, ix]), np.zeros(3)
    if shape == "convex_hull":
        pts = np.asarray(g["points"], dtype=np.float64)
        faces = np.asarray(convex_hull_faces(pts))
        origin = pts.mean(axis=0)
        a, b, c = (pts[faces[:, k]] - origin for k in range(3))
        vol = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6
        com = origin + (vol[:, None] * (a + b + c) / 4).sum(axis=0) / vol.sum()
        # Second moments of each tetrahedron (origin, a, b, c) about the origin, then shifted to the centre.
        cov = np.zeros((3, 3))
        for va, vb, vc_, v in zip(a, b, c, vol):
            s = va + vb + vc_
            cov += v / 20 * (np.outer(va, va) + np.outer(vb, vb) + np.outer(vc_, vc_) + np.outer(s, s))
        density = mass / vol.sum()
        cov *= density
        d = com - origin
        cov -= mass * np.outer(d, d)
        inertia = np.trace(cov) * np.eye(3) - cov
        return np.diag(inertia).copy(), com  # off-diagonal terms are small for the shapes drawn; kept out
    return np.zeros(3), np.zeros(3)


class Recorder:
    """Records a World: `capture()` takes a frame, `record(steps, every)`
    steps and captures, `save_html(path)` writes the replay, `series(name)`
    and `plot(...)` give measures over time.

    Each frame holds every body's pose, kinetic and potential energy,
    the deepest contact penetration of the last step and the largest
    constraint violation. Bodies added or removed while recording appear
    and vanish in the replay when they did.
    """

    def __init__(self, world: tether.World) -> None:
        if not isinstance(world, tether.World):
            raise TypeError(f"world: expected a tether.World, got {type(world).__name__}")
        self.world = world
        self.frames: list[Frame] = []
        #: Per body id: {"shape", "kind", "geometry", "mass"}.
        self.bodies: dict[int, dict[str, Any]] = {}
        self._inertia: dict[int, tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]] = {}

    def __len__(self) -> int:
        return len(self.frames)

    def __repr__(self) -> str:
        span = f", t={self.frames[0].time:g}..{self.frames[-1].time:g} s" if self.frames else ""
        return f"Recorder({len(self.frames)} frames, {len(self.bodies)} bodies{span})"

    def capture(self) -> Frame:
        """Takes one frame of the World as it is now and returns it."""
        w = self.world
        bodies = w.bodies()
        ids = tuple(b.id for b in bodies)
        for b in bodies:
            if b.id not in self.bodies:
                geometry = _json_geometry(b.geometry)
                self.bodies[b.id] = {"shape": b.shape, "kind": b.kind, "geometry": geometry, "mass": b.mass}
                if b.kind == "dynamic":
                    self._inertia[b.id] = _inertia_body(b.shape, b.geometry, b.mass)
        pos, rot = w.positions(), w.rotations()
        vel, ang = w.velocities(), w.angular_velocities()
        kinetic = potential = 0.0
        g = np.asarray(w.gravity)
        dyn = [i for i, b in enumerate(ids) if b in self._inertia]
        if dyn:
            masses = np.array([self.bodies[ids[i]]["mass"] for i in dyn])
            moments = np.array([self._inertia[ids[i]][0] for i in dyn])
            coms = np.array([self._inertia[ids[i]][1] for i in dyn])
            q = rot[dyn]
            centre = pos[dyn] + _rotate(q, coms)
            conj = q * np.array([-1, -1, -1, 1])
            w_body = _rotate(conj, ang[dyn])
            kinetic = float(0.5 * (masses * (vel[dyn] ** 2).sum(axis=1)).sum() + 0.5 * (moments * w_body**2).sum())
            potential = float(-(masses * (centre @ g)).sum())
        depths = [c.depth for c in w.contacts()]
        constraints = w.constraints()
        violations = [c.violation for c in constraints]
        anchors = np.array([[*a, *b] for a, b in (c.anchors for c in constraints)], dtype=np.float64).reshape(-1, 6)
        frame = Frame(
            time=w.time,
            ids=ids,
            positions=pos,
            rotations=rot,
            anchors=anchors,
            kinetic_energy=kinetic,
            potential_energy=potential,
            penetration=max([0.0, *depths]),
            joint_error=max([0.0, *violations]),
        )
        self.frames.append(frame)
        return frame

    def record(self, steps: int, every: int = 1, *, dt: Optional[float] = None) -> None:
        """Steps the World `steps` times (of dt, default the World's) and
        captures a frame after every `every`-th step; the first frame is
        captured before stepping if none was taken yet."""
        for value, name, low in ((steps, "steps", 0), (every, "every", 1)):
            if isinstance(value, bool) or not isinstance(value, int):
                raise TypeError(f"{name}: expected an integer, got {type(value).__name__}")
            if value < low:
                raise ValueError(f"{name}: must be at least {low}, got {value}")
        if not self.frames:
            self.capture()
        done = 0
        while done < steps:
            n = min(every, steps - done)
            self.world.step(dt=dt, steps=n)
            done += n
            self.capture()

    @property
    def times(self) -> npt.NDArray[np.float64]:
        """The frames' times, s."""
        return np.array([f.time for f in self.frames])

    def series(self, name: str) -> npt.NDArray[np.float64]:
        """One measure per frame: "energy" (kinetic + potential), "kinetic_energy",
        "potential_energy" (J; dynamic bodies, potential from gravity),
        "penetration" (deepest contact of the last step, m) or "joint_error"
        (largest constraint violation, m)."""
        if name == "energy":
            return np.array([f.kinetic_energy + f.potential_energy for f in self.frames])
        if name not in QUANTITIES:
            raise ValueError(f"name: expected one of {', '.join(QUANTITIES)}, got {name!r}")
        return np.array([getattr(f, name) for f in self.frames])

    def plot(
        self, quantities: Union[str, Iterable[str]] = ("energy", "penetration", "joint_error"), *, ax: Any = None, path: Any = None
    ) -> Any:
        """Plots measures over time with matplotlib (the `plot` extra): one
        axes per quantity (see `series`), or all on `ax` when given. Saves
        the figure to `path` when given. Returns the matplotlib Figure."""
        try:
            import matplotlib

            if ax is None and path is not None:
                matplotlib.use("Agg", force=False)
            import matplotlib.pyplot as plt
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError('Recorder.plot needs matplotlib: pip install "tether-physics[plot]"') from e
        names = [quantities] if isinstance(quantities, str) else list(quantities)
        for n in names:
            if n not in QUANTITIES:
                raise ValueError(f"quantities: expected names from {', '.join(QUANTITIES)}, got {n!r}")
        if not names:
            raise ValueError("quantities: name at least one")
        t = self.times
        if ax is not None:
            for n in names:
                ax.plot(t, self.series(n), label=f"{n} ({QUANTITIES[n]})")
            ax.set_xlabel("time (s)")
            ax.legend()
            fig = ax.figure
        else:
            fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(7, 2.2 * len(names) + 0.6), squeeze=False)
            for a, n in zip(axes[:, 0], names):
                a.plot(t, self.series(n))
                a.set_ylabel(f"{n.replace('_', ' ')} ({QUANTITIES[n]})")
                a.grid(alpha=0.3)
            axes[-1, 0].set_xlabel("time (s)")
            fig.tight_layout()
        if path is not None:
            fig.savefig(path)
        return fig

    # The replay.

    def _scene(self) -> dict[str, Any]:
        shapes = {}
        for bid, b in self.bodies.items():
            entry: dict[str, Any] = {"shape": b["shape"], "kind": b["kind"], "geometry": b["geometry"]}
            if b["shape"] == "convex_hull":
                entry["faces"] = [list(f) for f in convex_hull_faces(b["geometry"]["points"])]
            elif b["shape"] == "mesh":
                # The triangles are drawn as given; the geometry need not repeat them.
                g = b["geometry"]
                entry["geometry"] = {"two_sided": g["two_sided"]}
                entry["vertices"], entry["faces"] = g["vertices"], g["triangles"]
            elif b["shape"] == "heightfield":
                g = b["geometry"]
                vertices, faces = heightfield_mesh(g["heights"], g["scale"])
                entry["geometry"] = {"scale": g["scale"]}
                entry["vertices"], entry["faces"] = vertices.tolist(), faces.tolist()
            shapes[str(bid)] = entry
        layouts: list[list[int]] = []
        layout_of: dict[tuple[int, ...], int] = {}
        frame_layout, frame_times, chunks, lines, line_counts = [], [], [], [], []
        for f in self.frames:
            if f.ids not in layout_of:
                layout_of[f.ids] = len(layouts)
                layouts.append(list(f.ids))
            frame_layout.append(layout_of[f.ids])
            frame_times.append(f.time)
            chunks.append(np.hstack([f.positions, f.rotations]).astype("<f4").tobytes())
            lines.append(f.anchors.astype("<f4").tobytes())
            line_counts.append(len(f.anchors))
        return {
            "bodies": shapes,
            "layouts": layouts,
            "frameLayout": frame_layout,
            "times": frame_times,
            "poses": base64.b64encode(b"".join(chunks)).decode("ascii"),
            "anchors": base64.b64encode(b"".join(lines)).decode("ascii"),
            "anchorCounts": line_counts,
            "gravity": list(self.world.gravity),
        }

    def save_html(self, path: Union[str, pathlib.Path], *, title: str = "tether replay") -> pathlib.Path:
        """Writes the replay as one self-contained HTML file and returns its
        path. Captures a frame first if none was taken."""
        if not self.frames:
            self.capture()
        data = json.dumps(self._scene(), separators=(",", ":")).replace("</", "<\\/")
        page = (
            _PAGE.replace("%%TITLE%%", html.escape(title))
            .replace("%%VERSION%%", html.escape(tether.__version__))
            .replace("%%SCRIPT%%", _SCRIPT)
            .replace("%%DATA%%", data)
        )
        out = pathlib.Path(path)
        out.write_text(page, encoding="utf-8")
        return out


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="tether %%VERSION%% tether.viz.Recorder">
<title>%%TITLE%%</title>
<style>
  html, body { margin: 0; height: 100%; background: #1d2127; color: #dde3ea; font: 13px system-ui, sans-serif; overflow: hidden; }
  #view { position: absolute; inset: 0 0 44px 0; }
  canvas { width: 100%; height: 100%; display: block; cursor: grab; }
  #bar { position: absolute; left: 0; right: 0; bottom: 0; height: 44px; display: flex; align-items: center; gap: 10px; padding: 0 12px; background: #272c34; box-sizing: border-box; }
  #bar button { width: 64px; height: 28px; background: #3a414c; color: inherit; border: 1px solid #4b5360; border-radius: 4px; cursor: pointer; }
  #slider { flex: 1; }
  #clock { min-width: 150px; text-align: right; font-variant-numeric: tabular-nums; }
  #title { position: absolute; left: 12px; top: 8px; opacity: 0.75; pointer-events: none; }
  #error { position: absolute; inset: 0; display: none; align-items: center; justify-content: center; }
</style>
</head>
<body>
<div id="view"><canvas id="canvas"></canvas><div id="title">%%TITLE%%</div><div id="error"></div></div>
<div id="bar">
  <button id="play" title="play / pause (space)">Pause</button>
  <input id="slider" type="range" min="0" max="0" value="0" step="1" aria-label="time">
  <select id="speed" title="playback speed"><option>0.25</option><option>0.5</option><option selected>1</option><option>2</option><option>4</option></select>
  <span id="clock"></span>
</div>
<script id="data" type="application/json">%%DATA%%</script>
<script>
%%SCRIPT%%
</script>
</body>
</html>
"""

_SCRIPT = r"""
"use strict";
(function () {
  const data = JSON.parse(document.getElementById("data").textContent);
  const canvas = document.getElementById("canvas");
  const slider = document.getElementById("slider");
  const playButton = document.getElementById("play");
  const clock = document.getElementById("clock");
  const speedSelect = document.getElementById("speed");

  // Poses: per frame, per body of its layout, x y z qx qy qz qw as float32.
  const raw = atob(data.poses);
  const bytes = new Uint8Array(raw.length);
  for (let i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
  const poses = new Float32Array(bytes.buffer);
  // Constraints: per frame, per constraint, its two anchors (world frame).
  const rawA = atob(data.anchors);
  const bytesA = new Uint8Array(rawA.length);
  for (let i = 0; i < rawA.length; i++) bytesA[i] = rawA.charCodeAt(i);
  const anchors = new Float32Array(bytesA.buffer);
  const anchorStart = new Int32Array(data.times.length + 1);
  for (let f = 0; f < data.times.length; f++) anchorStart[f + 1] = anchorStart[f] + 6 * data.anchorCounts[f];
  const frameCount = data.times.length;
  const frameStart = new Int32Array(frameCount + 1);
  for (let f = 0; f < frameCount; f++) frameStart[f + 1] = frameStart[f] + 7 * data.layouts[data.frameLayout[f]].length;

  // ---- small vector helpers ----
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const norm = (a) => { const l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; };

  // ---- meshes in the body frame: flat arrays of positions and normals ----
  function sphereMesh(r, hh, rings) {
    // A capsule of half height hh along y (a sphere when hh = 0).
    const P = [], N = [], I = [];
    const seg = 32, half = rings;
    for (let i = 0; i <= 2 * half + 1; i++) {
      const upper = i <= half;
      const k = upper ? i : i - 1;
      const th = (k / (2 * half)) * Math.PI;
      const y0 = Math.cos(th), s = Math.sin(th);
      for (let j = 0; j <= seg; j++) {
        const ph = (j / seg) * 2 * Math.PI;
        const nx = s * Math.cos(ph), nz = s * Math.sin(ph);
        N.push(nx, y0, nz);
        P.push(r * nx, r * y0 + (upper ? hh : -hh), r * nz);
      }
    }
    const row = seg + 1;
    for (let i = 0; i < 2 * half + 1; i++)
      for (let j = 0; j < seg; j++) {
        const a = i * row + j, b = a + row;
        I.push(a, a + 1, b, b, a + 1, b + 1);
      }
    return expand(P, N, I);
  }
  function expand(P, N, I) {
    const p = new Float32Array(I.length * 3), n = new Float32Array(I.length * 3);
    I.forEach((v, k) => { for (let c = 0; c < 3; c++) { p[3 * k + c] = P[3 * v + c]; n[3 * k + c] = N[3 * v + c]; } });
    return { p, n };
  }
  function boxMesh(h) {
    const P = [], N = [];
    const faces = [[0, 1], [0, -1], [1, 1], [1, -1], [2, 1], [2, -1]];
    for (const [ax, sgn] of faces) {
      const u = (ax + 1) % 3, v = (ax + 2) % 3;
      const corner = (a, b) => { const c = [0, 0, 0]; c[ax] = sgn * h[ax]; c[u] = a * h[u]; c[v] = b * h[v]; return c; };
      let quad = [corner(-1, -1), corner(1, -1), corner(1, 1), corner(-1, 1)];
      if (sgn < 0) quad = quad.reverse();
      const nrm = [0, 0, 0]; nrm[ax] = sgn;
      for (const k of [0, 1, 2, 0, 2, 3]) { P.push(...quad[k]); N.push(...nrm); }
    }
    return { p: new Float32Array(P), n: new Float32Array(N) };
  }
  function hullMesh(points, faces) {
    const P = [], N = [];
    for (const [a, b, c] of faces) {
      const nrm = norm(cross(sub(points[b], points[a]), sub(points[c], points[a])));
      for (const k of [a, b, c]) { P.push(...points[k]); N.push(...nrm); }
    }
    return { p: new Float32Array(P), n: new Float32Array(N) };
  }

  // ---- the scene's extent, for the camera and the size of planes ----
  let lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  const radius = {};
  for (const [id, b] of Object.entries(data.bodies)) {
    const g = b.geometry;
    radius[id] = b.shape === "sphere" ? g.radius : b.shape === "box" ? Math.hypot(...g.half_extents)
      : b.shape === "capsule" ? g.radius + g.half_height
      : b.shape === "convex_hull" ? Math.max(...g.points.map((q) => Math.hypot(...q)))
      : b.vertices ? b.vertices.reduce((m, q) => Math.max(m, Math.hypot(...q)), 0) : 0;
  }
  for (let f = 0; f < frameCount; f++) {
    const ids = data.layouts[data.frameLayout[f]];
    for (let k = 0; k < ids.length; k++) {
      if (data.bodies[ids[k]].shape === "plane") continue;
      const o = frameStart[f] + 7 * k, r = radius[ids[k]];
      for (let c = 0; c < 3; c++) { lo[c] = Math.min(lo[c], poses[o + c] - r); hi[c] = Math.max(hi[c], poses[o + c] + r); }
    }
  }
  if (!isFinite(lo[0])) { lo = [-1, -1, -1]; hi = [1, 1, 1]; }
  const centre = [0, 1, 2].map((c) => (lo[c] + hi[c]) / 2);
  const extent = Math.max(1, Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]));

  // ---- WebGL ----
  const gl = canvas.getContext("webgl", { antialias: true, preserveDrawingBuffer: true });
  if (!gl) {
    const e = document.getElementById("error");
    e.style.display = "flex";
    e.textContent = "This browser has no WebGL: the replay cannot be drawn.";
    return;
  }
  const vs = `attribute vec3 aPos; attribute vec3 aNrm;
    uniform mat4 uModel; uniform mat4 uViewProj;
    varying vec3 vNrm; varying vec3 vWorld;
    void main() { vec4 w = uModel * vec4(aPos, 1.0); vWorld = w.xyz; vNrm = mat3(uModel) * aNrm; gl_Position = uViewProj * w; }`;
  const fs = `precision mediump float;
    uniform vec3 uColor; uniform vec3 uLight; uniform float uChecker; uniform float uCell; uniform vec3 uEye;
    varying vec3 vNrm; varying vec3 vWorld;
    void main() {
      vec3 n = normalize(vNrm);
      if (!gl_FrontFacing) n = -n;
      vec3 base = uColor;
      if (uChecker > 0.5) {
        vec3 c = floor(vWorld / uCell);
        float k = mod(c.x + c.y + c.z, 2.0);
        base *= 0.82 + 0.18 * k;
      }
      float diff = max(dot(n, uLight), 0.0);
      float hemi = 0.5 + 0.5 * n.y;
      vec3 v = normalize(uEye - vWorld);
      float spec = pow(max(dot(reflect(-uLight, n), v), 0.0), 32.0) * 0.25;
      gl_FragColor = vec4(base * (0.28 + 0.22 * hemi + 0.62 * diff) + vec3(spec), 1.0);
    }`;
  function shader(type, src) {
    const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    return s;
  }
  const prog = gl.createProgram();
  gl.attachShader(prog, shader(gl.VERTEX_SHADER, vs));
  gl.attachShader(prog, shader(gl.FRAGMENT_SHADER, fs));
  gl.linkProgram(prog);
  gl.useProgram(prog);
  const loc = {};
  for (const n of ["uModel", "uViewProj", "uColor", "uLight", "uChecker", "uCell", "uEye"]) loc[n] = gl.getUniformLocation(prog, n);
  const aPos = gl.getAttribLocation(prog, "aPos"), aNrm = gl.getAttribLocation(prog, "aNrm");

  function upload(mesh) {
    const pb = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, pb); gl.bufferData(gl.ARRAY_BUFFER, mesh.p, gl.STATIC_DRAW);
    const nb = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, nb); gl.bufferData(gl.ARRAY_BUFFER, mesh.n, gl.STATIC_DRAW);
    return { pb, nb, count: mesh.p.length / 3 };
  }
  const palette = [[0.90, 0.42, 0.30], [0.30, 0.62, 0.90], [0.96, 0.76, 0.26], [0.40, 0.78, 0.45],
                   [0.72, 0.46, 0.88], [0.25, 0.80, 0.78], [0.93, 0.50, 0.66], [0.62, 0.70, 0.30]];
  const meshes = {};
  let dynamicIndex = 0;
  const planeSize = extent * 3;
  for (const [id, b] of Object.entries(data.bodies)) {
    const g = b.geometry;
    let mesh, color, checker = 0;
    if (b.shape === "sphere") mesh = sphereMesh(g.radius, 0, 12);
    else if (b.shape === "capsule") mesh = sphereMesh(g.radius, g.half_height, 8);
    else if (b.shape === "box") mesh = boxMesh(g.half_extents);
    else if (b.shape === "convex_hull") mesh = hullMesh(g.points, b.faces);
    else if (b.shape === "mesh" || b.shape === "heightfield") {
      // Flat-shaded triangles, lit from either side; checkered like the ground.
      mesh = hullMesh(b.vertices, b.faces);
      checker = 1;
    }
    else if (b.shape === "plane") {
      // A square of the plane around the scene, in the body frame (the plane through its origin).
      const n = norm(g.normal);
      const t = norm(Math.abs(n[1]) < 0.9 ? cross(n, [0, 1, 0]) : cross(n, [1, 0, 0]));
      const s = cross(n, t);
      // Centred below the scene: its centre's offset along the plane.
      const m = sub(centre, n.map((x) => x * dot(n, centre)));
      const c = (a, bb) => [0, 1, 2].map((k) => m[k] + planeSize * (a * t[k] + bb * s[k]));
      const P = [], N = [];
      for (const [a, bb] of [[-1, -1], [-1, 1], [1, 1], [-1, -1], [1, 1], [1, -1]]) { P.push(...c(a, bb)); N.push(...n); }
      mesh = { p: new Float32Array(P), n: new Float32Array(N) };
      checker = 1;
    }
    if (b.shape === "plane" || b.shape === "heightfield" || (b.shape === "mesh" && b.kind === "fixed")) color = [0.62, 0.64, 0.67];
    else if (b.kind === "fixed") color = [0.48, 0.50, 0.54];
    else color = palette[dynamicIndex++ % palette.length];
    meshes[id] = { ...upload(mesh), color, checker, shape: b.shape };
  }

  const lineBuffer = gl.createBuffer();
  const identity = new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);

  // ---- camera: orbit about a target ----
  const cam = { yaw: 0.6, pitch: 0.4, dist: extent * 1.1, target: centre.slice() };
  function viewProj(aspect) {
    const cp = Math.cos(cam.pitch);
    const eye = [cam.target[0] + cam.dist * cp * Math.sin(cam.yaw), cam.target[1] + cam.dist * Math.sin(cam.pitch),
                 cam.target[2] + cam.dist * cp * Math.cos(cam.yaw)];
    const f = norm(sub(cam.target, eye)), r = norm(cross(f, [0, 1, 0])), u = cross(r, f);
    const view = [r[0], u[0], -f[0], 0, r[1], u[1], -f[1], 0, r[2], u[2], -f[2], 0, -dot(r, eye), -dot(u, eye), dot(f, eye), 1];
    const near = cam.dist / 200, far = cam.dist * 20 + planeSize * 2, t = 1 / Math.tan(0.4);
    const proj = [t / aspect, 0, 0, 0, 0, t, 0, 0, 0, 0, (far + near) / (near - far), -1, 0, 0, (2 * far * near) / (near - far), 0];
    const m = new Float32Array(16);
    for (let i = 0; i < 4; i++) for (let j = 0; j < 4; j++) {
      let s = 0; for (let k = 0; k < 4; k++) s += proj[k * 4 + j] * view[i * 4 + k];
      m[i * 4 + j] = s;
    }
    return { m, eye };
  }
  function model(o) {
    const x = poses[o], y = poses[o + 1], z = poses[o + 2];
    const qx = poses[o + 3], qy = poses[o + 4], qz = poses[o + 5], qw = poses[o + 6];
    return new Float32Array([
      1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qz * qw), 2 * (qx * qz - qy * qw), 0,
      2 * (qx * qy - qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz + qx * qw), 0,
      2 * (qx * qz + qy * qw), 2 * (qy * qz - qx * qw), 1 - 2 * (qx * qx + qy * qy), 0,
      x, y, z, 1]);
  }

  // ---- playback ----
  const hash = new URLSearchParams(location.hash.slice(1));
  let frame = Math.min(Math.max(parseInt(hash.get("frame") || "0", 10) || 0, 0), frameCount - 1);
  let playing = !hash.has("frame") && frameCount > 1;
  let simTime = data.times[frame] || 0;
  let last = null;
  slider.max = String(frameCount - 1);
  function setPlaying(p) { playing = p; playButton.textContent = p ? "Pause" : "Play"; last = null; }
  setPlaying(playing);
  playButton.onclick = () => {
    if (!playing && frame === frameCount - 1) { frame = 0; simTime = data.times[0]; }
    setPlaying(!playing);
  };
  slider.oninput = () => { frame = parseInt(slider.value, 10); simTime = data.times[frame]; setPlaying(false); };
  window.addEventListener("keydown", (e) => { if (e.code === "Space") { e.preventDefault(); playButton.onclick(); } });

  function draw() {
    const w = canvas.clientWidth * devicePixelRatio, h = canvas.clientHeight * devicePixelRatio;
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    gl.viewport(0, 0, canvas.width, canvas.height);
    gl.clearColor(0.114, 0.129, 0.153, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    const { m, eye } = viewProj(canvas.width / Math.max(1, canvas.height));
    gl.uniformMatrix4fv(loc.uViewProj, false, m);
    gl.uniform3fv(loc.uLight, norm([0.4, 1.0, 0.6]));
    gl.uniform3fv(loc.uEye, eye);
    gl.uniform1f(loc.uCell, Math.max(0.25, Math.pow(10, Math.round(Math.log10(extent / 8)))));
    const ids = data.layouts[data.frameLayout[frame]];
    for (let k = 0; k < ids.length; k++) {
      const mesh = meshes[ids[k]];
      gl.uniformMatrix4fv(loc.uModel, false, model(frameStart[frame] + 7 * k));
      gl.uniform3fv(loc.uColor, mesh.color);
      gl.uniform1f(loc.uChecker, mesh.checker);
      gl.bindBuffer(gl.ARRAY_BUFFER, mesh.pb); gl.enableVertexAttribArray(aPos); gl.vertexAttribPointer(aPos, 3, gl.FLOAT, false, 0, 0);
      gl.bindBuffer(gl.ARRAY_BUFFER, mesh.nb); gl.enableVertexAttribArray(aNrm); gl.vertexAttribPointer(aNrm, 3, gl.FLOAT, false, 0, 0);
      gl.drawArrays(gl.TRIANGLES, 0, mesh.count);
    }
    // Constraints as lines between their anchors.
    const count = data.anchorCounts[frame];
    if (count > 0) {
      gl.uniformMatrix4fv(loc.uModel, false, identity);
      gl.uniform3fv(loc.uColor, [0.95, 0.95, 0.92]);
      gl.uniform1f(loc.uChecker, 0);
      gl.bindBuffer(gl.ARRAY_BUFFER, lineBuffer);
      gl.bufferData(gl.ARRAY_BUFFER, anchors.subarray(anchorStart[frame], anchorStart[frame + 1]), gl.DYNAMIC_DRAW);
      gl.vertexAttribPointer(aPos, 3, gl.FLOAT, false, 0, 0);
      gl.disableVertexAttribArray(aNrm);
      gl.vertexAttrib3f(aNrm, 0, 1, 0);
      gl.drawArrays(gl.LINES, 0, 2 * count);
    }
    slider.value = String(frame);
    clock.textContent = `t = ${data.times[frame].toFixed(3)} s   ${frame + 1} / ${frameCount}`;
  }
  function tick(now) {
    if (playing) {
      if (last !== null) {
        simTime += ((now - last) / 1000) * parseFloat(speedSelect.value);
        while (frame < frameCount - 1 && data.times[frame + 1] <= simTime) frame++;
        if (frame === frameCount - 1) setPlaying(false);
      }
      last = now;
    }
    draw();
    requestAnimationFrame(tick);
  }

  // ---- mouse and touch: drag turns, right-drag or shift-drag pans, wheel zooms ----
  let drag = null;
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("pointerdown", (e) => { drag = { x: e.clientX, y: e.clientY, pan: e.button === 2 || e.shiftKey }; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.pan) {
      const s = cam.dist / canvas.clientHeight;
      const r = [Math.cos(cam.yaw), 0, -Math.sin(cam.yaw)];
      const sp = Math.sin(cam.pitch), cp = Math.cos(cam.pitch);
      const u = [-sp * Math.sin(cam.yaw), cp, -sp * Math.cos(cam.yaw)];
      for (let c = 0; c < 3; c++) cam.target[c] += s * (-dx * r[c] + dy * u[c]);
    } else {
      cam.yaw -= dx * 0.008;
      cam.pitch = Math.min(1.55, Math.max(-1.55, cam.pitch + dy * 0.008));
    }
  });
  canvas.addEventListener("wheel", (e) => { e.preventDefault(); cam.dist *= Math.exp(e.deltaY * 0.001); }, { passive: false });

  window.tetherReplay = { frameCount, get frame() { return frame; }, set frame(f) { frame = f; simTime = data.times[f]; setPlaying(false); }, camera: cam, play: () => setPlaying(true), pause: () => setPlaying(false) };
  // The first frame is drawn now, not at the first animation frame: a page dumped or printed
  // before the browser's first paint still shows the frame and the clock.
  draw();
  requestAnimationFrame(tick);
})();
"""
