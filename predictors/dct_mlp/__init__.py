"""The trajectory-space forecaster ``dct_mlp``: an MLP over the DCT coefficients of the
observed motion (siMLPe-style), optionally with motion attention.

* :mod:`.model`: the network and its configurations;
* :class:`DCTMLPForecaster` / :class:`DCTMLP` (``predictors.make("dct_mlp")``): the protocol
  wrapper over the shipped weights or ``checkpoint=PATH``;
* training: ``python -m predictors.train --model dct_mlp ...``.

Importing this package imports torch.
"""

from .forecaster import DCTMLP, DCTMLPForecaster
from .model import CONFIGS, DCTMLPConfig, dct_matrix

__all__ = ["CONFIGS", "DCTMLP", "DCTMLPConfig", "DCTMLPForecaster", "dct_matrix"]
