"""The Gymnasium environments over the Rust simulator ``commaware._core.Sim``.

One class per registered id; every number, random draw and reward is computed in Rust
(``commaware_core::sim``). These classes only build the spaces, seed, and render.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from commaware import _core

__all__ = ["ChannelLearningEnv", "CommAwareEnv", "TargetTrackingEnv", "action_space", "observation_space"]

RENDER_FPS = 10


def observation_space(sim: _core.Sim | _core.BatchSim) -> spaces.Dict:
    """The single-env observation space: float32 Boxes with the bounds the Rust core clips to."""
    return spaces.Dict(
        {key: spaces.Box(low=low, high=high, dtype=np.float32) for key, (low, high) in sim.observation_bounds().items()}
    )


def action_space(scenario: _core.Scenario) -> spaces.Space[Any]:
    """``Box(-1, 1, (2,), float32)`` for continuous actions, ``Discrete(1 + n_headings * n_speeds)`` otherwise."""
    if scenario.to_dict()["action_type"] == "discrete":
        return spaces.Discrete(scenario.n_discrete_actions)
    return spaces.Box(low=-1.0, high=1.0, shape=(2,), dtype=np.float32)


def build_scenario(task: str, scenario: str | _core.Scenario | None, overrides: dict[str, Any]):
    """The validated scenario of an environment of ``task``: a preset name (``None``: the task's default preset,
    ``Scenario.default_preset(task)``) or a ``Scenario``, plus overrides."""
    if "task" in overrides:
        raise ValueError("invalid task: fixed by the environment id, not a keyword")
    if isinstance(scenario, _core.Scenario):
        fields = scenario.to_dict()
        if fields["task"] == task and not overrides:
            return scenario  # validated when it was built: the env takes it as it is
        fields.pop("task")
        # Another task or more keys: every field of the given scenario (so the base preset is irrelevant), then the
        # overrides.
        return _core.Scenario(task=task, **{**fields, **overrides})
    if scenario is not None and not isinstance(scenario, str):
        raise ValueError(f"invalid scenario: must be a preset name or a commaware.Scenario, got {type(scenario)}")
    preset = _core.Scenario.default_preset(task) if scenario is None else scenario
    return _core.Scenario(preset, task=task, **overrides)


def _rebuild(cls: type[_CommAwareEnv], config: dict[str, Any]) -> _CommAwareEnv:
    return cls(**config)


class _CommAwareEnv(gym.Env[dict[str, np.ndarray], Any]):
    """Shared implementation; see the subclasses for the specification."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": RENDER_FPS}
    _task: ClassVar[str]

    def __init__(self, render_mode: str | None = None, scenario: str | _core.Scenario | None = None, **overrides: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"invalid render_mode: {render_mode!r}, expected one of {self.metadata['render_modes']}")
        self._config: dict[str, Any] = {"render_mode": render_mode, "scenario": scenario, **overrides}
        self.scenario = build_scenario(self._task, scenario, overrides)
        self._sim = _core.Sim(self.scenario)
        self.observation_space = observation_space(self._sim)
        self.action_space = action_space(self.scenario)
        self.render_mode = render_mode
        self._renderer: Any = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Starts an episode: a new ground truth, prior measurements, target and robot (all from ``seed``)."""
        if options:
            raise ValueError(f"invalid options: this environment takes none, got {sorted(options)}")
        super().reset(seed=seed)
        obs, info = self._sim.reset(int(self.np_random.integers(0, 2**63)))
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """One step of ARCHITECTURE.md sec. 3 (move, measure, target moves, sense, Kalman update, reward)."""
        obs, reward, terminated, truncated, info = self._sim.step(action)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """``rgb_array``: a uint8 (H, W, 3) frame; ``human``: draws into a window."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from commaware.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.render_mode, self.metadata["render_fps"])
        return self._renderer.draw(self.render_state())

    def render_state(self) -> dict[str, Any]:
        """The full state as arrays (the truth included, for analysis and plots): ``truth_snr_db`` (ny, nx),
        ``mean_db``/``std_db``/``p_connect`` (H, W), ``trajectory`` (t + 1, 2), ``measurements`` (k, 2),
        ``target``, ``target_estimate`` (2,), ``target_cov`` (2, 2), workspace bounds, obstacles, base station."""
        return self._sim.render_state()

    @property
    def has_target(self) -> bool:
        """Whether the env's task has a target (tracking, comm-aware)."""
        return self._task != "channel_learning"

    def true_target(self) -> np.ndarray:
        """The true target position x(t) [m], shape (2,): the truth, for analysis and episode records (a policy
        sees only the observation); cheaper than ``render_state()``, which also builds the belief maps."""
        return self._sim.target()

    def trajectory(self) -> np.ndarray:
        """The robot's positions q(0..t) [m], shape (t + 1, 2)."""
        return self._sim.trajectory()

    def close(self) -> None:
        """Closes the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def planner_action(
        self,
        objective: str,
        gamma: float | None = None,
        horizon: int = _core.GREEDY_HORIZON,
        beam_width: int = _core.NONMYOPIC_BEAM_WIDTH,
        value: _core.LeafValue | None = None,
    ) -> Any:
        """The planner's action for the current state, from the robot's belief only (read at truth-cell centres).

        Args:
            objective: ``"chnl"`` (Eq. 12-13), ``"tgt"`` (Eq. 19-20), ``"tot"`` (Eq. 21 with the scenario's
                gamma(t), or ``gamma``), ``"unaware"`` (sensing quality alone), ``"chnl_optimal"`` (the position
                minimising the averaged variance after one more measurement).
            gamma: the weight of J_chnl in ``"tot"``; ``None`` uses the scenario's schedule.
            horizon: 1 is the greedy planner; H > 1 the receding-horizon (non-myopic) planner: the first move of
                the H-step path maximising the summed objective (beam search over ``beam_width`` paths, the target
                predicted with the scenario's A, J_chnl along the path exact), see ``planning::plan_horizon``.
            beam_width: paths kept per step of the receding-horizon search.
            value: a learned leaf value (``commaware.LeafValue``, horizon > 1): the search takes the first move of
                the final path maximising its summed objective plus V(its leaf's features), ``planning::value``.

        Returns:
            An element of ``action_space``: u / u_max (float32 (2,)) or the nearest discrete action (int).
        """
        return self._sim.planner_action(objective, gamma, horizon, beam_width, value)

    def planner_leaves(
        self,
        objective: str,
        gamma: float | None = None,
        horizon: int = _core.NONMYOPIC_HORIZON,
        beam_width: int = _core.NONMYOPIC_BEAM_WIDTH,
        value: _core.LeafValue | None = None,
    ) -> dict[str, Any]:
        """The receding-horizon planner's final paths (``Sim.planner_leaves``): ``action``, ``actions``,
        ``features`` (B, len(LEAF_FEATURES)), ``values``, ``scores``, ``chosen``."""
        return self._sim.planner_leaves(objective, gamma, horizon, beam_width, value)

    def clairvoyant_action(
        self,
        objective: str,
        gamma: float | None = None,
        horizon: int = _core.NONMYOPIC_HORIZON,
        beam_width: int = _core.NONMYOPIC_BEAM_WIDTH,
        channel: bool = True,
        target: bool = True,
    ) -> Any:
        """The clairvoyant reference's action (``Sim.clairvoyant_action``): the beam search of ``planner_action``
        given the truth (``Sim.clairvoyance``): with ``channel`` P(connected) = 1{true SNR >= T} per truth cell,
        with ``target`` the target's true path x(t+1..t+H) (the belief's without). An analysis tool, not a
        policy: it reads the truth. The episode is unchanged by calling it."""
        return self._sim.clairvoyant_action(objective, gamma, horizon, beam_width, channel, target)

    def __reduce__(self) -> tuple[Any, ...]:
        # Pickles by its config (preset + overrides); the unpickled env is fresh (call reset).
        return (_rebuild, (type(self), self._config))


class ChannelLearningEnv(_CommAwareEnv):
    """Adaptive motion planning for channel learning (Sec. III-A, Figs. 3-6).

    ## Description

    A robot moves in a workspace W (possibly with obstacles) and measures the received SNR from a
    fixed base station q_b at each position it visits. The channel is path loss + correlated
    shadowing + multipath (Eq. 1-2), drawn anew each episode (or a user-supplied map). The robot
    predicts the SNR everywhere with the kriging predictor of Eq. 7 and its error variance
    (Eq. 10 with theta estimated, Eq. 11 with theta known). The goal is to move so that the
    spatially averaged prediction variance falls as fast as possible.

    ## Action Space

    ``action_type="continuous"`` (default): ``Box(-1, 1, (2,), float32)``. The action ``a`` is
    mapped into the disk ||u|| <= u_max by radial clipping: ``u = u_max a`` if ||a|| <= 1,
    ``u = u_max a / ||a||`` otherwise. ``action_type="discrete"``:
    ``Discrete(1 + n_headings * n_speeds)``: 0 stays, ``1 + h * n_speeds + s`` moves with heading
    ``2 pi h / n_headings`` (counter-clockwise from +x) and speed ``u_max (s + 1) / n_speeds``.
    The robot moves to q' = q + u (Sec. III-A); if q' is outside the free space W_f (or at the
    base station) it stays where it is (``info["moved"]`` is False).

    ## Observation Space

    A ``Dict``; ``maps`` is channel-first (C, H, W) on the belief grid (``map_shape``, default
    32 x 32; row 0 is the lowest y, column 0 the lowest x), every entry clipped to its bounds:

    | key | shape | entry | bounds |
    |-----|-------|-------|--------|
    | maps[0] | (H, W) | predicted SNR, (Y^(q) - T) / 10 dB, T the threshold | [-10, 10] |
    | maps[1] | (H, W) | predicted standard deviation, sigma(q) / sqrt(alpha) | [0, 10] |
    | maps[2] | (H, W) | connection probability Q((T - Y^(q)) / sigma(q)) | [0, 1] |
    | maps[3] | (H, W) | free space W_f (1 free, 0 obstacle) | {0, 1} |
    | maps[4] | (H, W) | 1 where a measurement (prior or own) lies in the cell | {0, 1} |
    | robot | (2,) | position, 2 (q - lo) / (hi - lo) - 1 per axis | [-1, 1] |
    | time | (1,) | t / max_episode_steps (the scenario key; see Episode End) | [0, 1] |

    The maps are the belief at the belief-grid cell centres. Every belief quantity that pays a
    reward or decides a planner's move is read where the truth is: at the centre of the truth
    cell containing the position (reception and measurements are per truth cell), so a measured
    cell is known exactly and its connection probability is 0 or 1.

    ## Rewards

    ``reward_mode="expected"`` (default): the decrease of the spatially averaged prediction
    variance over the free belief cells, (sigma^2_ave(k) - sigma^2_ave(k+1)) / alpha, alpha the
    scenario's shadowing variance. ``"realized"``: the decrease of the realised mean squared
    prediction error against the truth, divided by alpha. (The greedy planners
    ``planner_action("chnl")`` and ``planner_action("chnl_optimal")`` aim at the former.)

    ## Starting State

    Per episode: a new ground truth (``seed``), ``prior_fraction`` of the truth cells measured at
    random free cells (1 % in ``paper_learning``), the predictor fitted to them, the robot in a
    random free cell (or ``robot_start``).

    ## Episode End

    Never terminates. Truncated after ``max_episode_steps`` (200) by the ``TimeLimit`` of the
    registration (``gymnasium.make(..., max_episode_steps=n)`` changes it; the native vector env
    truncates itself at the same key). The ``time`` entry divides by the scenario's
    ``max_episode_steps`` key; ``gymnasium.make``'s own ``max_episode_steps`` argument only sets
    the ``TimeLimit``, so to shorten episodes with a matching ``time`` pass the key in the
    scenario too: ``gymnasium.make(id, max_episode_steps=n, scenario=Scenario(preset,
    max_episode_steps=n))`` (``make_vec`` and ``commaware.sb3`` pass it through).

    ## Arguments

    ``gymnasium.make("commaware/ChannelLearning-v0", render_mode=None, scenario="paper_learning",
    **overrides)``: ``scenario`` is a preset name (``commaware.scenarios.PRESETS``) or a
    ``commaware.Scenario``; every scenario key can be overridden by keyword (``alpha=3.0``,
    ``map_shape=(16, 16)``, ``action_type="discrete"``, ``truth_snr_db=array`` for a measured or
    ray-traced map over ``x``, ``y``, ...). Unknown keys and out-of-range values raise
    ``ValueError`` naming the key. ``info`` has the same keys every step: ``received``,
    ``trace_p``, ``expected_innovation``, ``realized_innovation``, ``p_connect``, ``anmse``,
    ``anmse_realized``, ``prediction_mse``, ``n_measurements``, ``moved`` (see ``Sim`` docs).

    ## Version History

    * v0 (revised in commaware 0.2): the belief of the reward and the planners is read at the
      truth cell's centre instead of the continuous position (a measured cell can no longer be
      believed connected while its packets are dropped); new observation entry ``time``.
    * v0: Initial version.
    """

    _task = "channel_learning"


class TargetTrackingEnv(_CommAwareEnv):
    """Communication-aware target tracking over a packet-dropping link (Sec. III-B, Figs. 7-9).

    ## Description

    A robot senses a moving target x(t+1) = A x(t) + zeta (Theta = E{zeta zeta^T}) with the
    distance-dependent noise Lambda(q, x) = T^T diag(g, rho g) T, g(r) = eta (r - r_s)^2 + eps
    (sweet spot r_s), and sends each observation to the base station, which runs a Kalman filter
    over a packet-dropping link (Eq. 15): the packet is received iff the true SNR at the robot is
    at least the threshold (Eq. 14). The robot does not know the channel: it learns it from the
    measurements along its path (Eq. 7-11) and must trade sensing quality against connectivity.

    ## Action Space

    As ``ChannelLearningEnv``: ``Box(-1, 1, (2,), float32)`` radially clipped into the disk
    ||u|| <= u_max, or ``Discrete(1 + n_headings * n_speeds)`` (0 stays). Infeasible moves stay.

    ## Observation Space

    The maps and robot entries of ``ChannelLearningEnv``, plus the base station's prediction of
    the target for the next step, x^(t+1|t) and P_x(t+1|t) (the robot's copy of the filter):

    | key | shape | entry | bounds |
    |-----|-------|-------|--------|
    | maps | (5, H, W) | predicted SNR, std, connection probability, free space, measured | as ChannelLearningEnv |
    | robot | (2,) | position, 2 (q - lo) / (hi - lo) - 1 | [-1, 1] |
    | target[0:2] | (2,) | x^(t+1\\|t), normalised like the robot | [-3, 3] |
    | target[2:4] | (2,) | sqrt(P_xx), sqrt(P_yy) divided by the half extent of W | [0, 3] |
    | target[4] | () | correlation P_xy / sqrt(P_xx P_yy) | [-1, 1] |
    | target[5:7] | (2,) | x^(t+1\\|t) - q relative to the robot, divided by the half extent of W | [-4, 4] |
    | time | (1,) | t / max_episode_steps | [0, 1] |

    ## Rewards

    ``reward_mode="expected"`` (default): tr E{I_x(t+1)} = Prob{connected at q'} tr(Lambda^-1)
    (Eq. 18-19), with the connection probability from the robot's predictor before it measures
    q' (read at the centre of q''s truth cell, where reception is decided) and Lambda at q' and
    the predicted target x^(t+1|t): exactly the objective J_tgt(u) of Eq. 19 that
    ``planner_action("tgt")`` maximises. It is the paper's objective, not the goal: the goal is a
    small tr P at the base station, and ``reward_mode="neg_trace_p"`` pays exactly that
    (-tr P(t+1|t+1) each step, so the return is -T times the time-averaged tr P that
    ``baselines.evaluate`` reports). ``"realized"``: lambda(t+1) tr(Lambda^-1(q', x(t+1))),
    the information really delivered. Both are divided by the largest possible tr(Lambda^-1),
    (1 + 1 / rho) / eps, so they lie in [0, 1]. ``"neg_trace_p"``: -tr P_x(t+1|t+1) [m^2].

    ## Starting State

    As ``ChannelLearningEnv``, plus the target drawn from N(target_x0, target_p0) and the base
    station's filter at x^(0|0) = target_x0, P(0|0) = target_p0.

    ## Episode End

    Never terminates. Truncated after ``max_episode_steps`` (200) by the registered ``TimeLimit``.

    ## Arguments

    ``gymnasium.make("commaware/TargetTracking-v0", render_mode=None, scenario="paper_tracking",
    **overrides)``, as ``ChannelLearningEnv``. ``info``: ``received`` (lambda(t+1)), ``trace_p``
    (tr P_x(t+1|t+1) [m^2]), ``expected_innovation`` (Eq. 19, unnormalised [m^-2]),
    ``realized_innovation`` [m^-2], ``p_connect``, ``anmse``, ``anmse_realized``,
    ``prediction_mse`` [dB^2], ``n_measurements``, ``moved``.

    ## Version History

    * v0 (revised in commaware 0.2): belief read at the truth cell's centre (reward, ``p_connect``,
      planners); observation entries ``target[5:7]`` (the target estimate relative to the robot)
      and ``time``.
    * v0: Initial version.
    """

    _task = "target_tracking"


class CommAwareEnv(_CommAwareEnv):
    """Combined channel learning and communication-aware tracking (Sec. III-C, Eq. 21).

    ## Description

    The world of ``TargetTrackingEnv``; the objective is J_tot = J_tgt + gamma(t) J_chnl, which
    for large gamma is pure channel learning (Sec. III-A) and for gamma = 0 pure
    communication-aware tracking (Sec. III-B). gamma(t) follows ``gamma_schedule``
    (``constant``: gamma; ``exponential`` (default): gamma gamma_decay^t, gamma_decay = 0.98;
    ``step``: gamma before step ``gamma_switch``, ``gamma_final`` after), so the robot learns
    the channel first and tracks later.

    ## Action Space

    As ``TargetTrackingEnv``.

    ## Observation Space

    As ``TargetTrackingEnv`` (``maps``, ``robot``, ``target``, ``time``), plus ``gamma`` (1,):
    gamma(t), the current weight of J_chnl in the reward, clipped to [0, 10].

    ## Rewards

    The planner's normalised J_tot of the action taken: J_tgt / ((1 + 1 / rho) / eps)
    + gamma(t) J_chnl / alpha, with J_chnl = sigma^2_k(q') (Eq. 12) from the predictor before it
    measures q'. ``reward_mode`` replaces the J_tgt term as in ``TargetTrackingEnv``
    (``"realized"``, ``"neg_trace_p"``).

    ## Starting State

    As ``TargetTrackingEnv``.

    ## Episode End

    Never terminates. Truncated after ``max_episode_steps`` (200) by the registered ``TimeLimit``.

    ## Arguments

    ``gymnasium.make("commaware/CommAware-v0", render_mode=None, scenario="paper_tracking",
    gamma=1.0, gamma_schedule="exponential", gamma_decay=0.98, **overrides)``; ``info`` as
    ``TargetTrackingEnv``.

    ## Version History

    * v0 (revised in commaware 0.2): belief read at the truth cell's centre; observation entries
      ``target[5:7]``, ``time`` and ``gamma``.
    * v0: Initial version.
    """

    _task = "comm_aware"
