"""Type stubs of the extension module commaware._core (checked by mypy.stubtest)."""

from collections.abc import Sequence
from typing import Any, Final, Literal, final

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str

# Every pyclass is @final: PyO3 classes cannot be subclassed from Python.

# ---- errors ----
class CommawareError(ValueError): ...
class InvalidParameterError(CommawareError): ...
class NotPositiveDefiniteError(CommawareError): ...
class OutsideWorkspaceError(CommawareError): ...
class InvalidStateError(CommawareError): ...

# ---- geometry ----
@final
class Workspace:
    def __new__(
        cls,
        x: tuple[float, float],
        y: tuple[float, float],
        resolution: float,
        obstacles: list[tuple[float, float, float, float]] = ...,
    ) -> Workspace: ...
    @property
    def shape(self) -> tuple[int, int]: ...
    @property
    def x(self) -> tuple[float, float]: ...
    @property
    def y(self) -> tuple[float, float]: ...
    @property
    def resolution(self) -> float: ...
    @property
    def obstacles(self) -> list[tuple[float, float, float, float]]: ...
    def grid_points(self) -> NDArray[np.float64]: ...
    def free_mask(self) -> NDArray[np.bool_]: ...
    def is_free(self, points: ArrayLike) -> NDArray[np.bool_]: ...
    def __getnewargs__(
        self,
    ) -> tuple[tuple[float, float], tuple[float, float], float, list[tuple[float, float, float, float]]]: ...

# ---- channel ----
@final
class ChannelParams:
    """Channel model parameters (Eq. 1-2); every None is the library default."""

    def __new__(
        cls,
        k_db: float | None = ...,
        n_pl: float | None = ...,
        alpha: float | None = ...,
        beta: float | None = ...,
        fading: str | None = ...,
        rician_k: float | None = ...,
        nakagami_m: float | None = ...,
    ) -> ChannelParams: ...
    @property
    def k_db(self) -> float: ...
    @property
    def n_pl(self) -> float: ...
    @property
    def alpha(self) -> float: ...
    @property
    def beta(self) -> float: ...
    @property
    def fading(self) -> str: ...
    @property
    def rician_k(self) -> float | None: ...
    @property
    def nakagami_m(self) -> float | None: ...
    @property
    def theta(self) -> NDArray[np.float64]: ...
    @property
    def multipath_db_var(self) -> float: ...
    @property
    def multipath_db_mean(self) -> float: ...
    def __eq__(self, value: object, /) -> bool: ...
    def __getnewargs__(self) -> tuple[float, float, float, float, str, float | None, float | None]: ...

@final
class ChannelMap:
    """A channel map on a workspace grid; every map property is (ny, nx) float64 [dB]."""

    @staticmethod
    def from_snr_db(ws: Workspace, base_station: ArrayLike, snr_db: ArrayLike) -> ChannelMap: ...
    @property
    def snr_db(self) -> NDArray[np.float64]: ...
    @property
    def path_loss_db(self) -> NDArray[np.float64]: ...
    @property
    def shadowing_db(self) -> NDArray[np.float64]: ...
    @property
    def multipath_db(self) -> NDArray[np.float64]: ...
    @property
    def workspace(self) -> Workspace: ...
    @property
    def base_station(self) -> tuple[float, float]: ...
    def at(self, points: ArrayLike) -> NDArray[np.float64]: ...

def simulate_channel(
    ws: Workspace, base_station: ArrayLike, params: ChannelParams | None = ..., seed: int = ...
) -> ChannelMap: ...

# ---- estimation ----
def estimate_path_loss(
    X: ArrayLike, y: ArrayLike, base_station: ArrayLike, beta: float | None = None, noise_var: float = 0.0
) -> tuple[NDArray[np.float64], float]:
    """``(theta (2,), alpha [dB^2])``: Eq. 4 (GLS) if ``beta`` [m] is given, Eq. 5 (OLS) if None."""

def estimate_beta(
    X: ArrayLike,
    y: ArrayLike,
    base_station: ArrayLike,
    alpha: float,
    theta: ArrayLike,
    weighted: bool = True,
    bin_width: float | None = None,
) -> float:
    """beta [m] from the binned empirical correlation of the residuals (Eq. 6)."""

def empirical_correlation(
    X: ArrayLike, y: ArrayLike, base_station: ArrayLike, theta: ArrayLike, bin_width: float | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """``(d [m], rho~ [dB^2], n_pairs)`` per non-empty distance bin."""

def estimate_beta_ml(X: ArrayLike, y: ArrayLike, base_station: ArrayLike, noise_var: float = 0.0) -> float:
    """beta [m] maximising the profile likelihood (theta, alpha maximised out)."""

def profile_log_likelihood(
    X: ArrayLike, y: ArrayLike, base_station: ArrayLike, beta: float, noise_var: float = 0.0
) -> float:
    """Concentrated Gaussian log-likelihood of ``beta`` [m], constants included."""

def estimate_base_station(
    X: ArrayLike,
    y: ArrayLike,
    beta: float | None = None,
    bounds: ArrayLike | None = None,
    initial: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """``(base_station (2,), theta (2,), alpha)``: q_b [m] jointly with theta and alpha."""

# ---- prediction ----
@final
class ChannelPredictor:
    """Incremental kriging predictor of the SNR [dB] (Eq. 7; variance Eq. 11 / Eq. 10)."""

    def __new__(
        cls,
        base_station: ArrayLike,
        theta: ArrayLike | None = None,
        alpha: float | None = None,
        beta: float | None = None,
        noise_var: float = 0.0,
    ) -> ChannelPredictor: ...
    def fit(self, X: ArrayLike, y: ArrayLike) -> None: ...
    def add(self, x: ArrayLike, y_i: float) -> None: ...
    def reserve(self, n: int) -> None: ...
    def refit(self) -> None: ...
    @property
    def theta_(self) -> NDArray[np.float64]: ...
    @property
    def alpha_(self) -> float: ...
    @property
    def beta_(self) -> float: ...
    @property
    def n_measurements(self) -> int: ...
    @property
    def noise_var(self) -> float: ...
    @property
    def theta_estimated(self) -> bool: ...
    def predict(self, Q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
    def connection_probability(self, Q: ArrayLike, threshold_db: float) -> NDArray[np.float64]: ...
    def set_belief_grid(self, grid: Workspace | ArrayLike) -> None: ...
    def belief_maps(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
    def averaged_variance_after(
        self, points: ArrayLike, mask: NDArray[np.bool_] | None = None
    ) -> NDArray[np.float64]: ...
    def averaged_variance(self, mask: NDArray[np.bool_] | None = None) -> float: ...

# ---- tracking ----
@final
class SensingModel:
    """Sensing noise: variance g(r) = eta (r - r_s)^2 + eps [m^2] along the line of sight, rho g(r) across."""

    def __new__(
        cls,
        eta: float | None = ...,
        eps: float | None = ...,
        rho: float | None = ...,
        r_s: float | None = ...,
    ) -> SensingModel: ...
    @property
    def eta(self) -> float: ...
    @property
    def eps(self) -> float: ...
    @property
    def rho(self) -> float: ...
    @property
    def r_s(self) -> float: ...
    def range_variance(self, r: float) -> float: ...
    def noise_cov(self, robot: ArrayLike, target: ArrayLike) -> NDArray[np.float64]: ...
    def info_trace(self, robot: ArrayLike, target: ArrayLike) -> float: ...
    def __getnewargs__(self) -> tuple[float, float, float, float]: ...

def sensing_noise_cov(
    robot: ArrayLike,
    target: ArrayLike,
    eta: float | None = ...,
    eps: float | None = ...,
    rho: float | None = ...,
    r_s: float | None = ...,
) -> NDArray[np.float64]: ...
def sensing_info_trace(
    robot: ArrayLike,
    target: ArrayLike,
    eta: float | None = ...,
    eps: float | None = ...,
    rho: float | None = ...,
    r_s: float | None = ...,
) -> float: ...

@final
class PacketDropKalman:
    """Kalman filter over a packet-dropping link (Eq. 15) with its information form (Eq. 16)."""

    def __new__(cls, A: ArrayLike, process_cov: ArrayLike, x0: ArrayLike, P0: ArrayLike) -> PacketDropKalman: ...
    def step(
        self, z: ArrayLike, meas_cov: ArrayLike, received: bool
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
    def predict(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
    def expected_innovation(self, meas_cov: ArrayLike, p_connect: float) -> NDArray[np.float64]: ...
    def expected_information(self, meas_cov: ArrayLike, p_connect: float) -> NDArray[np.float64]: ...
    @property
    def x(self) -> NDArray[np.float64]: ...
    @property
    def P(self) -> NDArray[np.float64]: ...
    @property
    def trace_p(self) -> float: ...
    @property
    def information(self) -> NDArray[np.float64]: ...
    @property
    def A(self) -> NDArray[np.float64]: ...
    @property
    def process_cov(self) -> NDArray[np.float64]: ...
    def __getnewargs__(
        self,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...
    def __getstate__(self) -> NDArray[np.float64]: ...
    def __setstate__(self, state: ArrayLike) -> None: ...

# ---- planning ----
@final
class GammaSchedule:
    """gamma(t) >= 0 of J_tot = J_tgt + gamma(t) J_chnl (Eq. 21): "constant", "exponential" or "step"."""

    def __new__(
        cls,
        kind: str,
        g0: float,
        decay: float | None = ...,
        g1: float | None = ...,
        t_switch: int | None = ...,
    ) -> GammaSchedule: ...
    def __call__(self, t: int) -> float: ...
    @property
    def kind(self) -> str: ...
    def __getnewargs__(self) -> tuple[str, float, float | None, float | None, int | None]: ...

#: The beam search's leaf features (``planning::value``), in order.
LEAF_FEATURES: Final[list[str]]

@final
class LeafValue:
    """A learned leaf value of the beam search: tanh MLP, ``V = out_offset + out_scale * mlp((f - mean) / std)``."""

    def __new__(
        cls,
        weights: Sequence[ArrayLike],
        biases: Sequence[ArrayLike],
        feature_mean: ArrayLike,
        feature_std: ArrayLike,
        out_scale: float = 1.0,
        out_offset: float = 0.0,
    ) -> LeafValue: ...
    @staticmethod
    def constant(c: float) -> LeafValue: ...
    def __call__(self, features: ArrayLike) -> NDArray[np.float64]: ...
    @property
    def shapes(self) -> list[tuple[int, int]]: ...

def plan_step(
    workspace: Workspace,
    predictor: ChannelPredictor,
    robot: ArrayLike,
    objective: str,
    u_max: float,
    target: ArrayLike | None = ...,
    threshold_db: float | None = ...,
    gamma: float | None = ...,
    sensing: SensingModel | None = ...,
    n_headings: int | None = ...,
    n_radii: int | None = ...,
    refine: bool = ...,
    at_cell_centres: bool = ...,
) -> tuple[NDArray[np.float64], float]: ...
def objective_values(
    workspace: Workspace,
    predictor: ChannelPredictor,
    points: ArrayLike,
    objective: str,
    target: ArrayLike | None = ...,
    threshold_db: float | None = ...,
    gamma: float | None = ...,
    sensing: SensingModel | None = ...,
    raw: bool = ...,
    at_cell_centres: bool = ...,
) -> NDArray[np.float64]: ...
def planner_candidates(
    u_max: float, n_headings: int | None = ..., n_radii: int | None = ...
) -> NDArray[np.float64]: ...

# ---- sim ----
# The planners' defaults, defined once in the Rust core (`planning::HorizonConfig`); the Literal
# types make stubtest check the values.
#: H of the receding-horizon (``nonmyopic``) planner.
NONMYOPIC_HORIZON: Final[Literal[12]]
#: B, the paths its beam search keeps per step (also ``planner_action``'s default ``beam_width``).
NONMYOPIC_BEAM_WIDTH: Final[Literal[16]]
#: ``planner_action``'s default ``horizon``: 1, the greedy planner.
GREEDY_HORIZON: Final[Literal[1]]

@final
class Scenario:
    """A validated scenario: a preset plus keyword overrides (every key of ``Scenario.keys()``)."""

    def __new__(cls, preset: str = ..., **overrides: Any) -> Scenario: ...
    @staticmethod
    def presets() -> list[str]: ...
    @staticmethod
    def default_preset(task: str) -> str:
        """The preset an environment of ``task`` uses when none is named."""
    @staticmethod
    def keys() -> list[str]: ...
    def to_dict(self) -> dict[str, Any]: ...
    @property
    def n_discrete_actions(self) -> int: ...
    def __getnewargs_ex__(self) -> tuple[tuple[str], dict[str, Any]]: ...
    def __eq__(self, value: object, /) -> bool: ...

@final
class Sim:
    """One environment over a Scenario (ARCHITECTURE.md sec. 3)."""

    def __new__(cls, scenario: Scenario) -> Sim: ...
    @property
    def scenario(self) -> Scenario: ...
    @property
    def t(self) -> int: ...
    def reset(self, seed: int) -> tuple[dict[str, NDArray[np.float32]], dict[str, Any]]: ...
    def step(self, action: ArrayLike) -> tuple[dict[str, NDArray[np.float32]], float, bool, bool, dict[str, Any]]: ...
    def observation_bounds(self) -> dict[str, tuple[NDArray[np.float32], NDArray[np.float32]]]: ...
    def planner_action(
        self,
        objective: str,
        gamma: float | None = None,
        horizon: int | None = None,
        beam_width: int | None = None,
        value: LeafValue | None = None,
    ) -> NDArray[np.float32] | int:
        """``horizon`` None: ``GREEDY_HORIZON``; ``beam_width`` None: ``NONMYOPIC_BEAM_WIDTH``; ``value``: a leaf
        value added to the final paths' objectives (horizon >= 2)."""
    def planner_leaves(
        self,
        objective: str,
        gamma: float | None = None,
        horizon: int | None = None,
        beam_width: int | None = None,
        value: LeafValue | None = None,
    ) -> dict[str, Any]:
        """The final paths (beam order): ``action``, ``actions``, ``features`` (B, len(LEAF_FEATURES)), ``values``,
        ``scores``, ``chosen``; ``horizon``/``beam_width`` None: ``NONMYOPIC_HORIZON``/``_BEAM_WIDTH``."""
    def clairvoyant_action(
        self,
        objective: str,
        gamma: float | None = None,
        horizon: int | None = None,
        beam_width: int | None = None,
        channel: bool = True,
        target: bool = True,
    ) -> NDArray[np.float32] | int:
        """The clairvoyant reference (an analysis tool that reads the truth, not a policy): ``planner_action``'s
        beam search given ``clairvoyance`` (its P(connected) with ``channel``, its target path with ``target``);
        ``horizon``/``beam_width`` None: ``NONMYOPIC_HORIZON``/``_BEAM_WIDTH``."""
    def clairvoyance(self, horizon: int) -> dict[str, NDArray[Any]]:
        """The truth of the next ``horizon`` steps: ``connected`` bool (ny, nx), true SNR >= T per truth cell, and
        ``targets`` (horizon, 2), x(t+1..t+horizon) [m] (from a copy of the episode's generator)."""
    def render_state(self) -> dict[str, Any]: ...
    def target(self) -> NDArray[np.float64]: ...
    def trajectory(self) -> NDArray[np.float64]: ...

@final
class BatchSim:
    """``num_envs`` environments stepped in parallel, GIL released: the caller plus a pool of
    ``num_threads - 1`` threads owned by the batch (recreated after a fork)."""

    def __new__(cls, scenario: Scenario, num_envs: int, num_threads: int | None = None) -> BatchSim: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def num_threads(self) -> int: ...
    def reset(self, seeds: ArrayLike) -> tuple[dict[str, NDArray[np.float32]], dict[str, NDArray[Any]]]: ...
    def step(
        self, actions: ArrayLike, next_seeds: ArrayLike
    ) -> tuple[
        dict[str, NDArray[np.float32]],
        NDArray[np.float64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        dict[str, NDArray[Any]],
        list[tuple[int, dict[str, NDArray[np.float32]], dict[str, Any]]],
    ]: ...
    def observation_bounds(self) -> dict[str, tuple[NDArray[np.float32], NDArray[np.float32]]]: ...
    def planner_action(
        self,
        index: int,
        objective: str,
        gamma: float | None = None,
        horizon: int | None = None,
        beam_width: int | None = None,
        value: LeafValue | None = None,
    ) -> NDArray[np.float32] | int: ...
    def planner_actions(
        self,
        objective: str,
        gamma: float | None = None,
        horizon: int | None = None,
        beam_width: int | None = None,
        indices: ArrayLike | None = None,
        value: LeafValue | None = None,
    ) -> NDArray[np.float32] | NDArray[np.int64]: ...
    def planner_leaves(
        self,
        objective: str,
        gamma: float | None = None,
        horizon: int | None = None,
        beam_width: int | None = None,
        indices: ArrayLike | None = None,
        value: LeafValue | None = None,
    ) -> dict[str, Any]:
        """Each sub-env's ``actions`` and its chosen final path's ``features`` (m, len(LEAF_FEATURES))."""
    def render_state(self, index: int) -> dict[str, Any]: ...

@final
class Team:
    """N robots over one base station's belief (``commaware_core::team``); ``Team(preset, **overrides)`` with the
    keys of ``Scenario`` plus ``n_robots`` and ``robot_starts``."""

    def __new__(cls, preset: str = "team_tracking", **overrides: Any) -> Team: ...
    @staticmethod
    def presets() -> list[str]: ...
    @staticmethod
    def team_keys() -> list[str]: ...
    @property
    def scenario(self) -> Scenario: ...
    def to_dict(self) -> dict[str, Any]: ...
    @property
    def n_robots(self) -> int: ...
    @property
    def t(self) -> int: ...
    def reset(self, seed: int) -> tuple[list[dict[str, NDArray[np.float32]]], list[dict[str, Any]], dict[str, Any]]: ...
    def step(
        self, actions: ArrayLike
    ) -> tuple[list[dict[str, NDArray[np.float32]]], float, list[float], list[dict[str, Any]], dict[str, Any]]: ...
    def observation_bounds(self) -> dict[str, tuple[NDArray[np.float32], NDArray[np.float32]]]: ...
    def planner_actions(
        self,
        team: str,
        objective: str,
        gamma: float | None = None,
        horizon: int | None = None,
        beam_width: int | None = None,
    ) -> NDArray[np.float32] | NDArray[np.int64]:
        """Every robot's planner action; ``horizon`` > 1 with ``"trace_p"``: the receding-horizon team planner
        (``sequential``: robots in turn, each conditioning on the earlier robots' H-step paths)."""
    def positions(self) -> NDArray[np.float64]: ...
    def trajectory(self, robot: int) -> NDArray[np.float64]: ...
    def target(self) -> NDArray[np.float64]: ...
    def backlog(self, robot: int) -> int: ...
    def render_state(self) -> dict[str, Any]: ...

@final
class BatchTeam:
    """``num_teams`` teams of one team scenario stepped in parallel (``commaware_core::team::BatchTeam``: rayon, GIL
    released; team k equals one ``Team`` on the same seeds, bit for bit, for any ``num_threads``). Row ``k N + i``
    of every per-robot output (and of ``actions``) is robot i of team k."""

    def __new__(
        cls, num_teams: int, preset: str = "team_tracking", num_threads: int | None = None, **overrides: Any
    ) -> BatchTeam: ...
    @property
    def num_teams(self) -> int: ...
    @property
    def n_robots(self) -> int: ...
    @property
    def num_threads(self) -> int: ...
    @property
    def scenario(self) -> Scenario: ...
    def t(self) -> NDArray[np.int64]: ...
    def reset(
        self, seeds: ArrayLike
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, NDArray[Any]], dict[str, NDArray[Any]]]:
        """``(obs, infos, team_infos)``: obs (M N, ...) with ``others`` (M N, N - 1, 2), infos (M N,) arrays, the
        stations' infos (M,) arrays."""
    def step(
        self, actions: ArrayLike, next_seeds: ArrayLike
    ) -> tuple[
        dict[str, NDArray[np.float32]],
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.bool_],
        dict[str, NDArray[Any]],
        dict[str, NDArray[Any]],
        list[tuple[int, dict[str, NDArray[np.float32]], dict[str, NDArray[Any]], dict[str, Any]]],
    ]:
        """``(obs, rewards (M,), terms (M N,), truncated (M,), infos, team_infos, finals)``; ``finals``: ``(k,
        last_obs, last_infos, last_team_info)`` of each team whose episode ended (it was reset with
        ``next_seeds[k]``)."""
    def observation_bounds(self) -> dict[str, tuple[NDArray[np.float32], NDArray[np.float32]]]: ...

@final
class Lawnmower:
    """The lawnmower planner of ``num_envs`` robots of one scenario: a boustrophedon sweep sized to the
    episode (``max_episode_steps * u_max``), planned at each episode start (``time`` = 0)."""

    def __new__(cls, scenario: Scenario, num_envs: int = 1) -> Lawnmower: ...
    @property
    def num_envs(self) -> int: ...
    def reset(self) -> None: ...
    def plan(self, start: ArrayLike) -> NDArray[np.float64]:
        """The sweep's waypoints from ``start`` (2,) [m], float64 (k, 2); the first row is ``start``."""
    def actions(self, robot: ArrayLike, time: ArrayLike) -> NDArray[np.float32] | NDArray[np.int64]:
        """The actions from the observations' ``robot`` (num_envs x 2 entries) and ``time`` (num_envs): float32
        (num_envs, 2), or int64 (num_envs,) for a discrete action space."""
