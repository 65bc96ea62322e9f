"""The motion-GAN predictor (the seed paper) and its L2-only twin ``residual_sup``.

* :mod:`.model`: generator, discriminator and the ``paper`` / ``small`` configurations;
* :mod:`.forecaster`: :class:`MotionGAN` / :class:`ResidualSup`, the protocol wrappers
  (``predict`` and a streaming form that carries the encoder state);
* training: ``python -m predictors.train --model motion_gan|residual_sup ...``.

Importing this package imports torch.
"""

from .forecaster import GeneratorForecaster, MotionGAN, ResidualSup, load_generator
from .model import CONFIGS, Discriminator, Generator, ModelConfig, get_config

__all__ = [
    "CONFIGS",
    "Discriminator",
    "Generator",
    "GeneratorForecaster",
    "ModelConfig",
    "MotionGAN",
    "ResidualSup",
    "get_config",
    "load_generator",
]
