"""Gymnasium environments built from tether bodies and constraints (the
`gym` extra: pip install "tether-physics[gym]").

    import gymnasium as gym
    import tether.envs  # registers tether/PendulumSwingUp-v0 and tether/BoxPush-v0

    env = gym.make("tether/PendulumSwingUp-v0")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

    # 64 of them, stepped together on all cores by tether.step_many:
    envs = gym.make_vec("tether/PendulumSwingUp-v0", num_envs=64, vectorization_mode="vector_entry_point")

- `PendulumSwingUpEnv`: Gymnasium's Pendulum-v1 task (same observation,
  reward and limits; the action normalised) played by a rigid body: a 1 m
  capsule of 1 kg hinged at its end to the world by two ball constraints,
  under gravity 10 m/s².
- `BoxPushEnv`: push a box across the floor to a goal with a kinematic ball
  (contacts and friction do the work).
- `TetherVectorEnv(env_class, num_envs)`: any of them, `num_envs` at a time,
  every World stepped at once by `tether.step_many`, with Gymnasium's
  next-step autoreset.

Each env's `world` is its tether.World, the same object across resets (a
reset restores a clean snapshot into it), so `tether.viz.Recorder(env.world)`
records episode after episode; `render_mode="rgb_array"` draws a top or side
view with numpy alone.
"""

from __future__ import annotations

import math
from typing import Any, Optional, SupportsFloat, cast

import numpy as np
import numpy.typing as npt

try:
    import gymnasium as gym
    from gymnasium import spaces
    from gymnasium.vector import AutoresetMode, VectorEnv
    from gymnasium.vector.utils import batch_space
except ImportError as e:  # pragma: no cover - depends on the environment
    raise ImportError('tether.envs needs gymnasium: pip install "tether-physics[gym]"') from e

import tether
from tether.viz import _inertia_body

__all__ = ["TetherEnv", "PendulumSwingUpEnv", "BoxPushEnv", "TetherVectorEnv"]

_Obs = npt.NDArray[np.float32]
_Act = npt.NDArray[np.float32]


def _positive_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name}: must be an integer >= 1, got {value!r}")
    return value


def _capsule_mask(px: Any, py: Any, a: Any, b: Any, radius: float) -> Any:
    """Pixels within radius of the segment a-b (a distance field, numpy only)."""
    d = np.asarray(b, dtype=np.float64) - a
    t = np.clip(((px - a[0]) * d[0] + (py - a[1]) * d[1]) / max(float(d @ d), 1e-12), 0.0, 1.0)
    return np.hypot(px - a[0] - t * d[0], py - a[1] - t * d[1]) <= radius


class TetherEnv(gym.Env[_Obs, _Act]):
    """A Gymnasium Env whose physics is one tether.World, stepped once per
    env step. A subclass builds the World (`_build`), picks a start
    (`_start`), applies an action before the step (`_act`, which may return
    a reward term of the state before it), and reads the outcome after it
    (`_outcome`: observation, reward term, terminated). `step()` and
    `TetherVectorEnv` both run act, step, outcome, so an episode is the
    same alone or in a vector.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, render_mode: Optional[str] = None, max_episode_steps: int = 200) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: expected None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.max_episode_steps = _positive_int(max_episode_steps, "max_episode_steps")
        self._world = self._build()
        self._blank = self._world.snapshot()
        self._steps = 0

    # What a subclass writes.

    def _build(self) -> tether.World:
        raise NotImplementedError

    def _start(self, options: dict[str, Any]) -> None:
        """Sets the World to an episode's start (drawing from self.np_random)."""
        raise NotImplementedError

    def _act(self, action: Any) -> float:
        raise NotImplementedError

    def _outcome(self) -> tuple[_Obs, float, bool]:
        raise NotImplementedError

    def _draw(self) -> npt.NDArray[np.uint8]:
        raise NotImplementedError

    # The Gymnasium API.

    @property
    def world(self) -> tether.World:
        """The tether.World being simulated (the same object across resets)."""
        return self._world

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None) -> tuple[_Obs, dict[str, Any]]:
        """Starts an episode from a clean copy of the World (no contact or
        constraint impulse of the last episode warm-starts it, so the same
        seed plays the same episode)."""
        super().reset(seed=seed)
        self._world.__setstate__(self._blank)
        self._start(dict(options or {}))
        self._steps = 0
        obs, _, _ = self._outcome()
        return obs, {}

    def step(self, action: Any) -> tuple[_Obs, SupportsFloat, bool, bool, dict[str, Any]]:
        """Applies the action for one step of the World's dt."""
        before = self._act(action)
        self._world.step()
        return self._finish(before)

    def _finish(self, before: float) -> tuple[_Obs, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated = self._outcome()
        self._steps += 1
        truncated = not terminated and self._steps >= self.max_episode_steps
        return obs, before + reward, terminated, truncated, {}

    def render(self) -> Optional[npt.NDArray[np.uint8]]:
        """With render_mode="rgb_array": a (256, 256, 3) uint8 image of the World."""
        return self._draw() if self.render_mode == "rgb_array" else None


# ---- the pendulum ----

#: Pendulum-v1's constants.
MAX_SPEED = 8.0
MAX_TORQUE = 2.0
PENDULUM_DT = 0.05
GRAVITY = 10.0
LENGTH = 1.0
MASS = 1.0
RADIUS = 0.05
#: The hinge: two ball constraints this far either side of the pivot, along z.
HINGE_HALF_WIDTH = 0.1


def _pose_state(theta: float, theta_dot: float) -> npt.NDArray[np.float64]:
    """get_state() of the pole at angle theta (0 upright, counter-clockwise
    about z) turning at theta_dot."""
    half = LENGTH / 2
    centre = half * np.array([-math.sin(theta), math.cos(theta), 0.0])
    rotation = [0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2)]
    velocity = np.cross([0.0, 0.0, theta_dot], centre)
    return np.concatenate([centre, rotation, velocity, [0.0, 0.0, theta_dot]])


def _angle(state: npt.NDArray[np.float64]) -> tuple[float, float]:
    """(theta, theta_dot) from get_state() of the pendulum's World."""
    return math.atan2(-state[0], state[1]), float(state[12])


def _normalize(theta: float) -> float:
    return ((theta + math.pi) % (2 * math.pi)) - math.pi


class PendulumSwingUpEnv(TetherEnv):
    """Swing a hinged pole up and balance it (Gymnasium's Pendulum-v1 task,
    simulated by tether).

    Observation: (cos θ, sin θ, θ̇) with θ = 0 upright, float32 Box
    [-1, 1] × [-1, 1] × [-8, 8]. Action: a float32 Box [-1, 1] of shape
    (1,), the torque about the hinge in units of 2 N·m (Pendulum-v1's
    [-2, 2] N·m, normalised). Reward: −(θ² + 0.1 θ̇² + 0.001 τ²), τ in N·m,
    θ normalised to [−π, π), from the state before the step. Each step is
    0.05 s; an episode is truncated after max_episode_steps (default 200)
    and never terminates. reset() starts at θ uniform in [−π, π) and θ̇ in
    [−1, 1], or at options["theta"], options["theta_dot"].
    """

    def __init__(self, render_mode: Optional[str] = None, max_episode_steps: int = 200) -> None:
        super().__init__(render_mode, max_episode_steps)
        high = np.array([1.0, 1.0, MAX_SPEED], dtype=np.float32)
        self.observation_space = cast("spaces.Space[_Obs]", spaces.Box(-high, high, dtype=np.float32))
        # Normalised, as RL libraries prefer: the torque is MAX_TORQUE times the action.
        self.action_space = cast("spaces.Space[_Act]", spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32))

    def _build(self) -> tether.World:
        w = tether.World(gravity=(0.0, -GRAVITY, 0.0), dt=PENDULUM_DT)
        half = LENGTH / 2
        # The capsule's caps end at the hinge and at the tip.
        pole = w.add_capsule(radius=RADIUS, half_height=half - RADIUS, mass=MASS, position=(0.0, half, 0.0))
        for z in (-HINGE_HALF_WIDTH, HINGE_HALF_WIDTH):
            w.add_ball_constraint(None, pole, anchor_a=(0.0, 0.0, z), anchor_b=(0.0, -half, z))
        self._inertia = float(_inertia_body("capsule", pole.geometry, MASS)[0][2])
        return w

    def _start(self, options: dict[str, Any]) -> None:
        theta = float(options.get("theta", self.np_random.uniform(-math.pi, math.pi)))
        theta_dot = float(options.get("theta_dot", self.np_random.uniform(-1.0, 1.0)))
        self._world.set_state(_pose_state(theta, theta_dot))

    def _act(self, action: Any) -> float:
        torque = MAX_TORQUE * float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        theta, theta_dot = _angle(self._world.get_state())
        # torque·dt as an angular impulse about z; the hinge turns it into rotation about the pivot.
        w = self._world.angular_velocities()
        w[0, 2] += torque * PENDULUM_DT / self._inertia
        self._world.set_angular_velocities(w)
        return -(_normalize(theta) ** 2 + 0.1 * theta_dot**2 + 0.001 * torque**2)

    def _outcome(self) -> tuple[_Obs, float, bool]:
        theta, theta_dot = _angle(self._world.get_state())
        if abs(theta_dot) > MAX_SPEED:  # Pendulum-v1 clips the angular speed
            theta_dot = math.copysign(MAX_SPEED, theta_dot)
            self._world.set_state(_pose_state(theta, theta_dot))
        return np.array([math.cos(theta), math.sin(theta), theta_dot], dtype=np.float32), 0.0, False

    def _draw(self, size: int = 256) -> npt.NDArray[np.uint8]:
        """The pole seen along the hinge, the hinge as a dot."""
        scale = size / (2.4 * LENGTH)
        ys, xs = np.mgrid[0:size, 0:size]
        px, py = (xs - size / 2) / scale, (size / 2 - ys) / scale
        theta, _ = _angle(self._world.get_state())
        tip = LENGTH * np.array([-math.sin(theta), math.cos(theta)])
        image = np.full((size, size, 3), 255, dtype=np.uint8)
        image[_capsule_mask(px, py, np.zeros(2), tip, 2 * RADIUS)] = (204, 77, 77)
        image[np.hypot(px, py) <= RADIUS] = (40, 40, 40)
        return image


# ---- the box push ----

ARENA = 2.0  # the floor's half width, m
BOX_HALF = 0.2
PUSHER_RADIUS = 0.1
PUSHER_SPEED = 1.0  # m/s at |action| = 1
GOAL_RADIUS = 0.1
PUSH_DT = 0.05


class BoxPushEnv(TetherEnv):
    """Push a 0.4 m box (10 kg, friction 0.5) across the floor onto a goal
    with a kinematic ball of radius 0.1 m whose velocity you set: contacts
    and friction decide what the box does.

    Observation (float32, shape (10,)): the ball's x, z; the box's x, z;
    cos and sin of the box's yaw; the box's velocity x, z; the goal's x, z.
    Action: float32 Box [-1, 1]², the ball's velocity in units of 1 m/s.
    Reward per step: −(distance box–goal) − 0.1 (distance ball–box) −
    0.01 |action|², +10 when the box's centre comes within 0.1 m of the
    goal, which terminates the episode. Steps of 0.05 s; truncated after
    max_episode_steps (default 200); the ball is kept on the 4 m × 4 m
    floor. reset() places box, ball and goal at random, apart, the box at a
    random yaw (or at options["box"], options["ball"], options["goal"], each
    (x, z), and options["yaw"], rad).
    """

    def __init__(self, render_mode: Optional[str] = None, max_episode_steps: int = 200) -> None:
        super().__init__(render_mode, max_episode_steps)
        big = np.full(10, 2 * ARENA, dtype=np.float32)
        big[4:6] = 1.0
        big[6:8] = 10.0
        self.observation_space = cast("spaces.Space[_Obs]", spaces.Box(-big, big, dtype=np.float32))
        self.action_space = cast("spaces.Space[_Act]", spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32))
        self._goal = np.zeros(2)

    def _build(self) -> tether.World:
        w = tether.World(dt=PUSH_DT)
        w.add_plane(normal=(0, 1, 0), friction=0.5)
        self._box = w.add_box(half_extents=(BOX_HALF,) * 3, position=(0.0, BOX_HALF, 0.0), mass=10.0, friction=0.5)
        self._ball = w.add_sphere(radius=PUSHER_RADIUS, position=(1.0, PUSHER_RADIUS, 0.0), kinematic=True, friction=0.5)
        return w

    def _start(self, options: dict[str, Any]) -> None:
        rng = self.np_random
        lim = ARENA - 0.5

        def spot(key: str, away_from: list[npt.NDArray[np.float64]], gap: float) -> npt.NDArray[np.float64]:
            if key in options:
                return np.asarray(options[key], dtype=np.float64).reshape(2)
            while True:
                p = rng.uniform(-lim, lim, size=2)
                if all(np.linalg.norm(p - q) > gap for q in away_from):
                    return p

        box = spot("box", [], 0.0)
        goal = spot("goal", [box], 0.8)
        ball = spot("ball", [box], 0.5)
        yaw = float(options.get("yaw", rng.uniform(-math.pi, math.pi)))
        self._goal = goal
        # The reset gave the World a new identity: fetch its bodies again
        # (plane, box, ball, in the order they were added).
        _, self._box, self._ball = self._world.bodies()
        self._world.set_positions([[box[0], BOX_HALF, box[1]], [ball[0], PUSHER_RADIUS, ball[1]]], bodies=[self._box, self._ball])
        self._world.set_rotations([[0.0, math.sin(yaw / 2), 0.0, math.cos(yaw / 2)]], bodies=[self._box])

    def _act(self, action: Any) -> float:
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0)
        v = PUSHER_SPEED * a
        x, _, z = self._world.positions()[2]
        # Kept on the floor: no velocity out of the arena.
        if abs(x) >= ARENA and v[0] * x > 0:
            v[0] = 0.0
        if abs(z) >= ARENA and v[1] * z > 0:
            v[1] = 0.0
        self._world.set_velocities([[v[0], 0.0, v[1]]], bodies=[self._ball])
        return -0.01 * float(a @ a)

    def _outcome(self) -> tuple[_Obs, float, bool]:
        pos, rot, vel = self._world.positions(), self._world.rotations(), self._world.velocities()
        box, ball = pos[1, [0, 2]], pos[2, [0, 2]]
        qx, qy, qz, qw = rot[1]
        yaw = math.atan2(2 * (qw * qy + qx * qz), 1 - 2 * (qy * qy + qx * qx))
        to_goal = float(np.linalg.norm(box - self._goal))
        done = to_goal < GOAL_RADIUS
        reward = -to_goal - 0.1 * float(np.linalg.norm(ball - box)) + (10.0 if done else 0.0)
        obs = np.array([*ball, *box, math.cos(yaw), math.sin(yaw), vel[1, 0], vel[1, 2], *self._goal], dtype=np.float32)
        return np.clip(obs, self.observation_space.low, self.observation_space.high), reward, done  # type: ignore[attr-defined]

    def _draw(self, size: int = 256) -> npt.NDArray[np.uint8]:
        """Seen from above: the box, the ball and the goal on the floor."""
        scale = size / (2 * ARENA)
        ys, xs = np.mgrid[0:size, 0:size]
        px, pz = (xs - size / 2) / scale, (ys - size / 2) / scale
        image = np.full((size, size, 3), 235, dtype=np.uint8)
        image[np.hypot(px - self._goal[0], pz - self._goal[1]) <= GOAL_RADIUS * 1.5] = (90, 180, 90)
        pos, rot = self._world.positions(), self._world.rotations()
        bx, bz = pos[1, 0], pos[1, 2]
        qx, qy, qz, qw = rot[1]
        yaw = math.atan2(2 * (qw * qy + qx * qz), 1 - 2 * (qy * qy + qx * qx))
        c, s = math.cos(yaw), math.sin(yaw)
        u, v = c * (px - bx) - s * (pz - bz), s * (px - bx) + c * (pz - bz)
        image[(np.abs(u) <= BOX_HALF) & (np.abs(v) <= BOX_HALF)] = (200, 140, 60)
        image[np.hypot(px - pos[2, 0], pz - pos[2, 2]) <= PUSHER_RADIUS] = (60, 90, 200)
        return image


# ---- many at once ----


class TetherVectorEnv(VectorEnv[_Obs, _Act, npt.NDArray[Any]]):
    """`num_envs` episodes of one TetherEnv class, every World stepped at
    once by tether.step_many (threads: as step_many). Sub-env i of
    reset(seed=s) is seeded s + i, as Gymnasium's SyncVectorEnv does, and
    plays exactly what `env_class().reset(seed=s + i)` would. Observations,
    rewards, terminations and truncations are arrays with one row per
    episode; an episode that ended is reset by the next step()
    (next-step autoreset), which returns its first observation with reward
    0. Keyword arguments go to each env (e.g. max_episode_steps).
    """

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, env_class: type[TetherEnv], num_envs: int, *, threads: Optional[int] = None, **kwargs: Any) -> None:
        if not (isinstance(env_class, type) and issubclass(env_class, TetherEnv)):
            raise TypeError(f"env_class: expected a TetherEnv subclass, got {env_class!r}")
        self.num_envs = _positive_int(num_envs, "num_envs")
        self.threads = threads
        self.envs = [env_class(**kwargs) for _ in range(num_envs)]
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._needs_reset = np.zeros(num_envs, dtype=bool)

    @property
    def worlds(self) -> list[tether.World]:
        """The sub-envs' tether.Worlds."""
        return [e.world for e in self.envs]

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None) -> tuple[_Obs, dict[str, Any]]:
        """Starts every episode; sub-env i is seeded seed + i."""
        super().reset(seed=seed)
        obs = [e.reset(seed=None if seed is None else seed + i, options=options)[0] for i, e in enumerate(self.envs)]
        self._needs_reset[:] = False
        return np.stack(obs), {}

    def step(self, actions: Any) -> tuple[_Obs, npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.bool_], dict[str, Any]]:
        """Applies one action per episode (shape (num_envs, ...)) and steps every World together."""
        actions = np.asarray(actions)
        n = self.num_envs
        obs: list[Optional[_Obs]] = [None] * n
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        before: dict[int, float] = {}
        for i, e in enumerate(self.envs):
            if self._needs_reset[i]:
                obs[i] = e.reset()[0]  # continues its own seeded stream
            else:
                before[i] = e._act(actions[i])
        tether.step_many([self.envs[i].world for i in before], threads=self.threads)
        for i, b in before.items():
            obs[i], rewards[i], terminated[i], truncated[i], _ = self.envs[i]._finish(b)
        self._needs_reset = terminated | truncated
        return np.stack(cast("list[_Obs]", obs)), rewards, terminated, truncated, {}


def _vector(env_class: type[TetherEnv]) -> Any:
    def make(num_envs: int, **kwargs: Any) -> TetherVectorEnv:
        return TetherVectorEnv(env_class, num_envs, **kwargs)

    return make


make_pendulum_vector = _vector(PendulumSwingUpEnv)
make_box_push_vector = _vector(BoxPushEnv)

gym.register(
    id="tether/PendulumSwingUp-v0",
    entry_point="tether.envs:PendulumSwingUpEnv",
    vector_entry_point="tether.envs:make_pendulum_vector",
)
gym.register(
    id="tether/BoxPush-v0",
    entry_point="tether.envs:BoxPushEnv",
    vector_entry_point="tether.envs:make_box_push_vector",
)
