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

# ---- prediction ----

# ---- tracking ----

# ---- planning ----

# ---- sim ----
