"""Gymnasium environments built from tether bodies and constraints (the
`gym` extra: pip install "tether-physics[gym]").

    import gymnasium as gym
    import tether.envs  # registers tether/PendulumSwingUp-v0

    env = gym.make("tether/PendulumSwingUp-v0")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

    # 64 of them, stepped together on all cores by tether.step_many:
    envs = gym.make_vec("tether/PendulumSwingUp-v0", num_envs=64, vectorization_mode="vector_entry_point")

`PendulumSwingUpEnv` is Gymnasium's Pendulum-v1 task (same observation,
reward and limits; the action normalised) played by a rigid body: a 1 m capsule of 1 kg
hinged at its end to the world by two ball constraints, under gravity
10 m/s². The action is the torque about the hinge, normalised to [-1, 1]. `PendulumSwingUpVectorEnv`
runs `num_envs` of them in parallel threads with `tether.step_many`, with
Gymnasium's next-step autoreset. `render_mode="rgb_array"` draws the pole
with numpy alone; for a 3D replay, record `env.unwrapped.world` (the same
World object across resets) with `tether.viz.Recorder`.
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

__all__ = ["PendulumSwingUpEnv", "PendulumSwingUpVectorEnv"]

_Obs = npt.NDArray[np.float32]

#: Pendulum-v1's constants.
MAX_SPEED = 8.0
MAX_TORQUE = 2.0
DT = 0.05
GRAVITY = 10.0
LENGTH = 1.0
MASS = 1.0
RADIUS = 0.05
#: The hinge: two ball constraints this far either side of the pivot, along z.
HINGE_HALF_WIDTH = 0.1


def _pendulum_world() -> tuple[tether.World, float]:
    """A pole hanging straight down from a hinge at the origin; returns the
    World and the pole's moment of inertia about its centre (z axis)."""
    w = tether.World(gravity=(0.0, -GRAVITY, 0.0), dt=DT)
    half = LENGTH / 2
    # The capsule's axis spans the pole: its caps end at the hinge and the tip.
    pole = w.add_capsule(radius=RADIUS, half_height=half - RADIUS, mass=MASS, position=(0.0, half, 0.0))
    for z in (-HINGE_HALF_WIDTH, HINGE_HALF_WIDTH):
        w.add_ball_constraint(None, pole, anchor_a=(0.0, 0.0, z), anchor_b=(0.0, -half, z))
    moments, _ = _inertia_body("capsule", pole.geometry, MASS)
    return w, float(moments[2])


def _pose_state(theta: float, theta_dot: float) -> npt.NDArray[np.float64]:
    """get_state() of the pole at angle theta (0 upright, counter-clockwise
    about z) turning at theta_dot."""
    half = LENGTH / 2
    d = np.array([-math.sin(theta), math.cos(theta), 0.0])
    centre = half * d
    rotation = [0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2)]
    velocity = np.cross([0.0, 0.0, theta_dot], centre)
    return np.concatenate([centre, rotation, velocity, [0.0, 0.0, theta_dot]])


def _angle(state: npt.NDArray[np.float64]) -> tuple[float, float]:
    """(theta, theta_dot) from get_state() of the one-body World."""
    x, y = state[0], state[1]
    return math.atan2(-x, y), float(state[12])


def _normalize(theta: float) -> float:
    return ((theta + math.pi) % (2 * math.pi)) - math.pi


def _reward(theta: float, theta_dot: float, torque: float) -> float:
    return -(_normalize(theta) ** 2 + 0.1 * theta_dot**2 + 0.001 * torque**2)


class _Pendulum:
    """One simulated pendulum: the World, a clean copy to reset from, and the
    torque impulse."""

    def __init__(self) -> None:
        world, self.inertia = _pendulum_world()
        self.blank = world.snapshot()
        self.world = world

    def reset(self, theta: float, theta_dot: float) -> None:
        # From the clean snapshot, so no constraint impulse of the last
        # episode warm-starts this one: the same seed gives the same episode.
        # In place (as unpickling does), so the World object stays the same
        # one, e.g. for a tether.viz.Recorder.
        self.world.__setstate__(self.blank)
        self.world.set_state(_pose_state(theta, theta_dot))

    def push(self, torque: float) -> None:
        """Applies torque·dt as an angular impulse about z; the hinge turns it
        into rotation about the pivot."""
        w = self.world.angular_velocities()
        w[0, 2] += torque * DT / self.inertia
        self.world.set_angular_velocities(w)

    def clip_speed(self) -> None:
        """Pendulum-v1 clips the angular speed to ±8 rad/s."""
        state = self.world.get_state()
        theta, theta_dot = _angle(state)
        if abs(theta_dot) > MAX_SPEED:
            self.world.set_state(_pose_state(theta, math.copysign(MAX_SPEED, theta_dot)))

    def observe(self) -> tuple[_Obs, float, float]:
        theta, theta_dot = _angle(self.world.get_state())
        return np.array([math.cos(theta), math.sin(theta), theta_dot], dtype=np.float32), theta, theta_dot


def _draw(state: npt.NDArray[np.float64], size: int = 256) -> npt.NDArray[np.uint8]:
    """The pole as a capsule in the x-y plane, the hinge as a dot."""
    scale = size / (2.4 * LENGTH)
    ys, xs = np.mgrid[0:size, 0:size]
    px, py = (xs - size / 2) / scale, (size / 2 - ys) / scale
    theta, _ = _angle(state)
    tip = LENGTH * np.array([-math.sin(theta), math.cos(theta)])
    t = np.clip((px * tip[0] + py * tip[1]) / (LENGTH * LENGTH), 0.0, 1.0)
    dist = np.hypot(px - t * tip[0], py - t * tip[1])
    image = np.full((size, size, 3), 255, dtype=np.uint8)
    image[dist <= 2 * RADIUS] = (204, 77, 77)
    image[np.hypot(px, py) <= RADIUS] = (40, 40, 40)
    return image


def _spaces() -> tuple[spaces.Box, spaces.Box]:
    high = np.array([1.0, 1.0, MAX_SPEED], dtype=np.float32)
    observation = spaces.Box(-high, high, dtype=np.float32)
    # Normalised, as RL libraries prefer: the torque is MAX_TORQUE times the action.
    action = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    return observation, action


class PendulumSwingUpEnv(gym.Env[_Obs, npt.NDArray[np.float32]]):
    """Swing a hinged pole up and balance it (Gymnasium's Pendulum-v1 task,
    simulated by tether).

    Observation: (cos θ, sin θ, θ̇) with θ = 0 upright, float32 Box
    [-1, 1] × [-1, 1] × [-8, 8]. Action: a float32 Box [-1, 1] of shape
    (1,), the torque about the hinge in units of 2 N·m (Pendulum-v1's
    [-2, 2] N·m, normalised). Reward: −(θ² + 0.1 θ̇² + 0.001 τ²), τ in N·m, θ
    normalised to [−π, π). Each step is 0.05 s; an episode is truncated
    after max_episode_steps (default 200) and never terminates. reset()
    starts at θ uniform in [−π, π) and θ̇ in [−1, 1] (seeded).

    `world` is the tether.World being simulated (replaced at each reset).
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": int(1 / DT)}

    def __init__(self, render_mode: Optional[str] = None, max_episode_steps: int = 200) -> None:
        if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps: must be an integer >= 1, got {max_episode_steps!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        observation, action = _spaces()
        self.observation_space = cast("spaces.Space[_Obs]", observation)
        self.action_space = cast("spaces.Space[npt.NDArray[np.float32]]", action)
        self.max_episode_steps = max_episode_steps
        self._sim = _Pendulum()
        self._steps = 0

    @property
    def world(self) -> tether.World:
        """The tether.World being simulated (the same object across resets)."""
        return self._sim.world

    def render(self) -> Optional[npt.NDArray[np.uint8]]:
        """With render_mode="rgb_array": the pendulum seen along the hinge, a
        (256, 256, 3) uint8 image drawn from the World's state."""
        if self.render_mode != "rgb_array":
            return None
        return _draw(self._sim.world.get_state())

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None) -> tuple[_Obs, dict[str, Any]]:
        """Starts an episode; options may give "theta" and "theta_dot" to start from."""
        super().reset(seed=seed)
        options = options or {}
        theta = float(options.get("theta", self.np_random.uniform(-math.pi, math.pi)))
        theta_dot = float(options.get("theta_dot", self.np_random.uniform(-1.0, 1.0)))
        self._sim.reset(theta, theta_dot)
        self._steps = 0
        obs, _, _ = self._sim.observe()
        return obs, {}

    def step(self, action: Any) -> tuple[_Obs, SupportsFloat, bool, bool, dict[str, Any]]:
        """Applies the torque for 0.05 s."""
        torque = MAX_TORQUE * float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        _, theta, theta_dot = self._sim.observe()
        reward = _reward(theta, theta_dot, torque)
        self._sim.push(torque)
        self._sim.world.step()
        self._sim.clip_speed()
        self._steps += 1
        obs, _, _ = self._sim.observe()
        return obs, reward, False, self._steps >= self.max_episode_steps, {}


class PendulumSwingUpVectorEnv(VectorEnv[_Obs, npt.NDArray[np.float32], npt.NDArray[Any]]):
    """`num_envs` PendulumSwingUpEnv episodes stepped together: the torques
    are applied, then every World is stepped at once by tether.step_many
    (threads: as step_many). Observations, rewards, terminations and
    truncations are arrays with one row per episode; an episode that ended
    is reset by the next step() (Gymnasium's next-step autoreset), which
    returns its first observation with reward 0.
    """

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, *, max_episode_steps: int = 200, threads: Optional[int] = None) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs: must be an integer >= 1, got {num_envs!r}")
        if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps: must be an integer >= 1, got {max_episode_steps!r}")
        self.num_envs = num_envs
        self.threads = threads
        self.max_episode_steps = max_episode_steps
        self.single_observation_space, self.single_action_space = _spaces()
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._sims = [_Pendulum() for _ in range(num_envs)]
        self._steps = np.zeros(num_envs, dtype=np.int64)
        self._needs_reset = np.zeros(num_envs, dtype=bool)

    @property
    def worlds(self) -> list[tether.World]:
        """The tether.Worlds of the current episodes."""
        return [s.world for s in self._sims]

    def _start(self, i: int) -> None:
        self._sims[i].reset(self.np_random.uniform(-math.pi, math.pi), self.np_random.uniform(-1.0, 1.0))
        self._steps[i] = 0

    def _observe(self) -> _Obs:
        return np.stack([s.observe()[0] for s in self._sims])

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None) -> tuple[_Obs, dict[str, Any]]:
        """Starts every episode (seeded as one stream)."""
        super().reset(seed=seed)
        for i in range(self.num_envs):
            self._start(i)
        self._needs_reset[:] = False
        return self._observe(), {}

    def step(self, actions: Any) -> tuple[_Obs, npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.bool_], dict[str, Any]]:
        """Applies one torque per episode, shape (num_envs, 1), for 0.05 s."""
        torques = MAX_TORQUE * np.clip(np.asarray(actions, dtype=np.float64).reshape(self.num_envs), -1.0, 1.0)
        rewards = np.zeros(self.num_envs)
        stepping = []
        for i, sim in enumerate(self._sims):
            if self._needs_reset[i]:
                self._start(i)
                continue
            _, theta, theta_dot = sim.observe()
            rewards[i] = _reward(theta, theta_dot, float(torques[i]))
            sim.push(float(torques[i]))
            stepping.append(i)
        tether.step_many([self._sims[i].world for i in stepping], threads=self.threads)
        for i in stepping:
            self._sims[i].clip_speed()
            self._steps[i] += 1
        truncated = np.zeros(self.num_envs, dtype=bool)
        truncated[stepping] = self._steps[stepping] >= self.max_episode_steps
        terminated = np.zeros(self.num_envs, dtype=bool)
        self._needs_reset = truncated | terminated
        return self._observe(), rewards, terminated, truncated, {}


gym.register(
    id="tether/PendulumSwingUp-v0",
    entry_point="tether.envs:PendulumSwingUpEnv",
    vector_entry_point="tether.envs:PendulumSwingUpVectorEnv",
)
