"""commaware: channel learning and communication-aware motion planning.

The numerics live in the Rust extension ``commaware._core``; this package re-exports its
public API and adds the Gymnasium environments. Equation numbers (Eq. 1-21) refer to the
paper "Channel Learning and Communication-Aware Motion Planning in Mobile Networks".
"""

from commaware import _core
from commaware._core import *  # noqa: F403  (the extension's __all__ is the public API)

__version__ = _core.__version__
__all__ = list(_core.__all__)
