"""Motion reconstruction from boundary conditions (thesis Chapter 2), and its Gaussian
generalisation (beyond the thesis).

| module | thesis |
|---|---|
| ``pca_basis`` | per-dimension PCA, Eq. 2.2 |
| ``boundary_conditions`` | boundary conditions ``b``, Eq. 2.5 |
| ``ridge_regression`` | exact solve Eq. 2.6/2.7, ridge solve Eq. 2.8-2.10 |
| ``curve_fitting`` | curve fitting Eq. 2.12 (and the Hermite extension) |
| ``operators`` | Eq. 2.10-2.12 folded into one precomputed affine map |
| ``lambda_selection`` | ``lam="auto"``: leave-one-out cross-validation |
| ``ridge_solver`` | the ridge solve's cached operators per ``lam`` (incl. Eq. 2.13 gains) |
| ``gaussian_prior`` | ``prior="gaussian"``: a trajectory prior learned from the demonstrations |
| ``prior_selection`` | its hyperparameters by leave-one-out |
| ``trajectory_distribution`` | Gaussian conditioning: posterior mean, std, covariance, samples |
| ``gaussian_conditioning`` | validated conditions (ends, via points, tol), gains per pattern |
| ``motion_basis`` | :class:`MotionBasis`: ``fit``, ``generate``, ``condition``, ``replan`` |
| ``lowpass`` | low-pass smoothing of components (beyond the thesis, issue 15) |
"""

from pcaimit.reconstruction.curve_fitting import linear_correction
from pcaimit.reconstruction.gaussian_prior import GaussianPrior, PriorHyperparameters
from pcaimit.reconstruction.lambda_selection import LamSelection
from pcaimit.reconstruction.motion_basis import MotionBasis
from pcaimit.reconstruction.prior_selection import PriorSelection
from pcaimit.reconstruction.trajectory_distribution import TrajectoryDistribution

__all__ = [
    "GaussianPrior",
    "LamSelection",
    "MotionBasis",
    "PriorHyperparameters",
    "PriorSelection",
    "TrajectoryDistribution",
    "linear_correction",
]
