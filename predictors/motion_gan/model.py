"""The motion-GAN networks: residual GRU encoder-decoder generator and a GRU discriminator.

Everything works on normalised used columns (``D = len(stats.used)``, 54 on the full
training set) plus a 15-way one-hot label (all zeros = "no label").

* :class:`Generator`: the encoder (a fused ``nn.GRU``) reads frames 0..n-2 of the history
  (optionally as first-order velocities, the paper's option: ``x_t - x_{t-1}``, zero at the
  first frame); the decoder (``nn.GRUCell``) starts from the encoder's last state and the
  last observed frame, adds a linear read-out of its state to its input (residual) and feeds
  back its own output (sampling-based, no teacher forcing). The label is concatenated to
  every encoder and decoder input.
* :class:`Discriminator`: a GRU over a motion sequence (the 25 predicted or true frames; the
  conditional variant also sees the observed frames first), then a linear layer; ``forward``
  returns the logit, :meth:`Discriminator.probability` the sigmoid (probability "real").
* :data:`CONFIGS`: ``paper`` (GRU 1024, the seed paper) and ``small`` (GRU 256, what the
  CPU budget of the shipped weights allows).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from ..config import ConfigDict

NUM_ACTIONS = 15


@dataclass(frozen=True)
class ModelConfig(ConfigDict):
    """Architecture and optimisation settings (saved in every checkpoint).

    Attributes:
        name: "paper", "small" or a custom name.
        hidden: generator GRU size (encoder and decoder cells, one layer each).
        disc_hidden: discriminator GRU size.
        encoder_velocity: feed first-order velocities to the encoder (the paper) instead of poses.
        conditional: the discriminator also sees the observed frames (0..49) before the 25.
        adv_weight: weight of the adversarial term in the generator loss, which is
            ``L2 + adv_weight * L_GAN``, i.e. equation 3 divided by lambda (adv_weight = 1 / lambda),
            so the L2 part keeps the residual_sup learning rate. 0 = residual_sup.
        label_dropout: probability that a training row's label is replaced by "no label".
        optimizer: "sgd" (the paper) or "adam".
        lr: learning rate (generator and discriminator).
        lr_decay: multiply lr by lr_decay every lr_decay_every iterations.
        lr_decay_every: that period, in iterations.
        clip: gradient-norm clip.
        batch_size: training batch.
    """

    name: str = "small"
    hidden: int = 256
    disc_hidden: int = 256
    encoder_velocity: bool = True
    conditional: bool = False
    adv_weight: float = 0.01  # lambda = 100 (pix2pix's value, the paper's reference [38])
    label_dropout: float = 0.25
    optimizer: str = "sgd"
    lr: float = 0.005
    lr_decay: float = 0.95
    lr_decay_every: int = 10000
    clip: float = 5.0
    batch_size: int = 16

    def architecture(self) -> dict[str, Any]:
        """The fields that fix the generator's weights' shapes and meaning."""
        return {"hidden": self.hidden, "encoder_velocity": self.encoder_velocity}


CONFIGS: dict[str, ModelConfig] = {
    "paper": ModelConfig(name="paper", hidden=1024, disc_hidden=1024),
    # Adam: at GRU 256 and <= 40k iterations, SGD 0.005 under-trains (the measurement is in
    # docs/results/measured_notes.md).
    "small": ModelConfig(name="small", hidden=256, disc_hidden=256, optimizer="adam", lr=0.001),
}

#: The models the training CLI builds: the motion GAN and the same generator with L2 alone.
MODEL_KINDS = ("motion_gan", "residual_sup")


def get_config(name: str, model: str = "motion_gan", **overrides) -> ModelConfig:
    """The named config for ``model`` ("motion_gan" or "residual_sup": adv_weight 0)."""
    if name not in CONFIGS:
        raise ValueError(f"unknown config {name!r}; known: {', '.join(CONFIGS)}")
    if model not in MODEL_KINDS:
        raise ValueError(f"unknown model {model!r}; known: {', '.join(MODEL_KINDS)}")
    cfg = CONFIGS[name]
    if model == "residual_sup":
        cfg = cfg.replace(adv_weight=0.0)
    return cfg.replace(**overrides) if overrides else cfg


def velocities(x: torch.Tensor) -> torch.Tensor:
    """(B, T, D) -> (B, T, D) first-order differences, zero at t = 0."""
    return torch.cat([torch.zeros_like(x[:, :1]), x[:, 1:] - x[:, :-1]], dim=1)


class Generator(nn.Module):
    """Residual GRU encoder-decoder (see the module docstring)."""

    def __init__(self, dim: int, hidden: int = 256, num_actions: int = NUM_ACTIONS, encoder_velocity: bool = True):
        super().__init__()
        self.dim, self.hidden, self.num_actions = int(dim), int(hidden), int(num_actions)
        self.encoder_velocity = bool(encoder_velocity)
        self.encoder = nn.GRU(self.dim + self.num_actions, self.hidden, batch_first=True)
        self.decoder = nn.GRUCell(self.dim + self.num_actions, self.hidden)
        self.readout = nn.Linear(self.hidden, self.dim)

    # -- pieces (shared by the batch and the streaming forms) ---------------------------------
    def encoder_inputs(
        self, frames: torch.Tensor, labels: torch.Tensor, previous: torch.Tensor | None = None
    ) -> torch.Tensor:
        """(B, T, D) normalised frames -> (B, T, D + 15) encoder inputs. ``previous`` (B, D):
        the frame before ``frames[:, 0]`` (None: the first frame has zero velocity)."""
        if self.encoder_velocity:
            if previous is None:
                x = velocities(frames)
            else:
                x = frames - torch.cat([previous[:, None], frames[:, :-1]], dim=1)
        else:
            x = frames
        return torch.cat([x, labels[:, None].expand(-1, x.shape[1], -1)], dim=-1)

    def encode(
        self,
        frames: torch.Tensor,
        labels: torch.Tensor,
        state: torch.Tensor | None = None,
        previous: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Run the encoder over (B, T, D) frames from ``state`` (B, H) (None: zeros); returns (B, H)."""
        if frames.shape[1] == 0:
            return state if state is not None else frames.new_zeros(frames.shape[0], self.hidden)
        h0 = None if state is None else state[None].contiguous()
        _, h = self.encoder(self.encoder_inputs(frames, labels, previous), h0)
        return h[0]

    def decode(self, state: torch.Tensor, last: torch.Tensor, labels: torch.Tensor, horizon: int) -> torch.Tensor:
        """From the encoder state (B, H) and the last observed frame (B, D): (B, horizon, D)."""
        outputs = []
        y, h = last, state
        for _ in range(int(horizon)):
            h = self.decoder(torch.cat([y, labels], dim=-1), h)
            y = y + self.readout(h)
            outputs.append(y)
        return torch.stack(outputs, dim=1)

    def forward(
        self, encoder_frames: torch.Tensor, decoder_input: torch.Tensor, labels: torch.Tensor, horizon: int = 25
    ) -> torch.Tensor:
        """encoder_frames (B, n-1, D) (frames 0..n-2), decoder_input (B, D) (frame n-1), labels
        (B, 15) -> (B, horizon, D) predicted frames n..n+horizon-1 (normalised)."""
        return self.decode(self.encode(encoder_frames, labels), decoder_input, labels, horizon)


class Discriminator(nn.Module):
    """GRU over a (B, T, D) sequence -> linear -> logit (sigmoid: probability it is real)."""

    def __init__(self, dim: int, hidden: int = 256):
        super().__init__()
        self.dim, self.hidden = int(dim), int(hidden)
        self.rnn = nn.GRU(self.dim, self.hidden, batch_first=True)
        self.head = nn.Linear(self.hidden, 1)

    def forward(self, seq: torch.Tensor) -> torch.Tensor:
        _, h = self.rnn(seq)
        return self.head(h[0]).squeeze(-1)

    def probability(self, seq: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.forward(seq))


def build_generator(cfg: ModelConfig, dim: int) -> Generator:
    return Generator(dim, cfg.hidden, NUM_ACTIONS, cfg.encoder_velocity)


def build_discriminator(cfg: ModelConfig, dim: int) -> Discriminator:
    return Discriminator(dim, cfg.disc_hidden)
