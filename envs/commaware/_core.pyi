"""Type stubs of the extension module commaware._core (checked by mypy.stubtest)."""

from typing import final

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

# ---- tracking ----

# ---- planning ----

# ---- sim ----
