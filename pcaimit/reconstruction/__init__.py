"""Motion reconstruction from boundary conditions (thesis Chapter 2).

| module | thesis |
|---|---|
| ``pca_basis`` | per-dimension PCA, Eq. 2.2 |
| ``boundary_conditions`` | boundary conditions ``b``, Eq. 2.5 |
| ``ridge_regression`` | exact solve Eq. 2.6/2.7, ridge solve Eq. 2.8-2.10 |
| ``curve_fitting`` | curve fitting Eq. 2.12 (and the Hermite extension) |
| ``operators`` | Eq. 2.10-2.12 folded into one precomputed affine map |
| ``lambda_selection`` | ``lam="auto"``: leave-one-out cross-validation |
| ``motion_basis`` | :class:`MotionBasis`: ``fit``, ``generate``, ``replan`` (Eq. 2.13) |
| ``lowpass`` | low-pass smoothing of components (beyond the thesis, issue 15) |
"""

from pcaimit.reconstruction.curve_fitting import linear_correction
from pcaimit.reconstruction.lambda_selection import LamSelection
from pcaimit.reconstruction.motion_basis import MotionBasis

__all__ = ["LamSelection", "MotionBasis", "linear_correction"]
