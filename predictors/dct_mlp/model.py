"""The trajectory-space forecaster: an MLP over the DCT coefficients of the observed motion.

The network follows siMLPe (Guo et al., "Back to MLP: A Simple Baseline for Human Motion
Prediction", WACV 2023), which showed that the graph networks of LTD / HisRep (Mao et al.
2019, 2020) are not needed once the trajectory is represented by its discrete cosine
transform along time:

1. the last ``input_len`` observed frames (normalised used columns, ``(B, T, D)``) are
   transformed along time by the orthonormal DCT-II (``T`` coefficients per column);
2. a linear layer mixes the columns (``D -> D``), ``blocks`` residual blocks each mix the
   temporal coefficients (``T -> T``) followed by a layer norm over the columns, and a last
   linear layer mixes the columns again;
3. the inverse DCT gives ``T`` frames; the first ``output_len`` of them, added to the last
   observed frame, are the forecast.

The block and output layers start at (near) zero, so an untrained network predicts the last
observed frame: the zero-velocity baseline is where training begins.

Optional *motion attention* (HisRep's idea): the latest ``key_len`` frames are matched
against every ``key_len``-frame sub-sequence of the observed past; the ``output_len`` frames
that followed each match (as displacements from the match's last frame) are averaged with the
softmax weights and enter the network as a second set of DCT channels. It lets periodic motion
(walking) continue the way it went before.

Longer horizons than ``output_len`` are made by feeding the forecast back in chunks of
``output_len`` frames (:meth:`DCTMLPNetwork.forward`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, cast

import torch
from torch import nn

from ..config import ConfigDict


@dataclass(frozen=True)
class DCTMLPConfig(ConfigDict):
    """Architecture and optimisation settings (saved in every checkpoint).

    Attributes:
        name: the preset ("small") or a custom name.
        input_len: observed frames the network reads (shorter histories are padded at the
            front with their first frame).
        output_len: frames one forward pass predicts (at most ``input_len``).
        blocks: residual temporal-mixing blocks.
        attention: use the motion-attention branch.
        key_len: frames of the attention's query and keys.
        attention_dim: size of the learned query/key projections.
        velocity_weight: weight of the velocity term of the loss (per-frame L2 norms of the
            position error plus this times those of the frame-to-frame differences' error).
        adv_weight: weight of the adversarial term (0: none; the discriminator sees the
            first ``adv_horizon`` predicted frames, after the observed ones when ``conditional``).
        adv_horizon: predicted frames the discriminator judges (up to 100, 4 s); the generator
            makes them by feeding its 25-frame chunks back, as it does at inference.
        adv_stride: the discriminator reads every ``adv_stride``-th of those frames (a 4 s
            sequence at stride 2 is 50 GRU steps: half the cost, the same span).
        target_len: future frames in each training window (25 to 100). The supervised loss is
            always on the first 25; a longer window only feeds the discriminator. An L2 twin of
            an adversarial run sets the same ``target_len`` so both draw the same windows.
        disc_hidden: the discriminator's GRU size.
        conditional: the discriminator also sees the observed frames before the predicted ones.
        label_dropout: unused (the model takes no action label); kept for the shared trainer.
        space: "expmap" (the 54 used exp-map columns, normalised) or "positions" (the 66
            body-frame coordinates of the 22 predicted joints, in metres, not normalised).
        train_horizon: predicted frames the supervised loss covers (at most 25); below
            ``output_len`` one pass, above it the chunked rollout is trained through.
        lr_schedule: "step" (``lr * lr_decay ** (it // lr_decay_every)``) or "cosine" (from
            ``lr`` to ``lr_min`` over ``lr_iterations``, then ``lr_min``).
        time_reversal: probability that a training window is played backwards (augmentation).
        optimizer: the optimiser's name.
        lr: the learning rate.
        lr_decay: the step schedule's factor.
        lr_decay_every: the step schedule's period (iterations).
        weight_decay: the optimiser's weight decay.
        clip: gradient-norm clip.
        batch_size: training batch.
    """

    name: str = "small"
    input_len: int = 50
    output_len: int = 25
    blocks: int = 48
    attention: bool = False
    key_len: int = 10
    attention_dim: int = 256
    velocity_weight: float = 1.0
    adv_weight: float = 0.0
    adv_horizon: int = 25
    adv_stride: int = 1
    target_len: int = 25
    disc_hidden: int = 256
    conditional: bool = False
    label_dropout: float = 0.0
    space: str = "expmap"
    train_horizon: int = 25
    lr_schedule: str = "step"
    lr_min: float = 1e-5
    lr_iterations: int = 40000
    time_reversal: float = 0.0
    optimizer: str = "adam"
    lr: float = 3e-4
    lr_decay: float = 0.7
    lr_decay_every: int = 2000
    weight_decay: float = 1e-4
    clip: float = 5.0
    batch_size: int = 128

    def architecture(self) -> dict[str, Any]:
        """The fields that fix the network's weights' shapes and meaning."""
        return {
            "input_len": self.input_len,
            "output_len": self.output_len,
            "blocks": self.blocks,
            "attention": self.attention,
            "key_len": self.key_len,
            "attention_dim": self.attention_dim,
            "space": self.space,
        }

    def __post_init__(self) -> None:
        if self.space not in ("expmap", "positions"):
            raise ValueError(f"space must be 'expmap' or 'positions', got {self.space!r}")
        if not 1 <= self.train_horizon <= 25:
            raise ValueError(
                f"train_horizon must be in [1, 25] (the protocol's predicted frames), got {self.train_horizon}"
            )
        if self.lr_schedule not in ("step", "cosine"):
            raise ValueError(f"lr_schedule must be 'step' or 'cosine', got {self.lr_schedule!r}")
        if not 0.0 <= self.time_reversal <= 1.0:
            raise ValueError(f"time_reversal must be in [0, 1], got {self.time_reversal}")
        if not 1 <= self.output_len <= self.input_len:
            raise ValueError(f"output_len must be in [1, input_len={self.input_len}], got {self.output_len}")
        if not 25 <= self.target_len <= 100:
            raise ValueError(
                f"target_len must be in [25, 100] (future frames of a training window, "
                f"at most 4 s), got {self.target_len}"
            )
        if not 1 <= self.adv_horizon <= self.target_len:
            raise ValueError(
                f"adv_horizon must be in [1, target_len={self.target_len}] (the discriminator "
                f"judges frames the training window holds), got {self.adv_horizon}"
            )
        if not 1 <= self.adv_stride <= self.adv_horizon:
            raise ValueError(f"adv_stride must be in [1, adv_horizon={self.adv_horizon}], got {self.adv_stride}")
        if self.attention and self.key_len + self.output_len >= self.input_len:
            raise ValueError(
                f"motion attention needs key_len + output_len < input_len "
                f"({self.key_len} + {self.output_len} >= {self.input_len})"
            )


CONFIGS: dict[str, DCTMLPConfig] = {
    "small": DCTMLPConfig(),
    "attention": DCTMLPConfig(name="attention", attention=True),
    # the position-space recipe: siMLPe's 10-frame output rolled out to 25, per-joint L2 plus
    # velocity, Adam 1e-3 cosine to 1e-5, batch 128, time-reversed windows half the time
    "positions": DCTMLPConfig(
        name="positions",
        space="positions",
        output_len=10,
        train_horizon=10,
        lr=1e-3,
        lr_schedule="cosine",
        lr_min=1e-5,
        time_reversal=0.5,
        batch_size=128,
    ),
}


def dct_matrix(n: int) -> torch.Tensor:
    """(n, n) orthonormal DCT-II matrix C: coefficients = C @ x along time; x = C.T @ coefficients."""
    k = torch.arange(n, dtype=torch.float64)[:, None]
    i = torch.arange(n, dtype=torch.float64)[None, :]
    c = math.sqrt(2.0 / n) * torch.cos(math.pi * (2 * i + 1) * k / (2 * n))
    c[0] /= math.sqrt(2.0)
    return c.float()


class TemporalBlock(nn.Module):
    """x + LayerNorm_columns(W x + b) on coefficients laid out (T, B, D): W (T, T) mixes the
    temporal coefficients of every column, the norm is over the D columns at each t.

    The (T, B, D) layout makes the mixing one matrix product over all B * D columns (and the
    norm a contiguous last-axis one), cheaper on CPU than a Linear over a transposed (B, D, T)
    tensor (measured in docs/results/measured_notes.md)."""

    def __init__(self, length: int, dim: int):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(length, length))
        self.bias = nn.Parameter(torch.zeros(length, 1))
        self.norm = nn.LayerNorm(dim)
        nn.init.xavier_uniform_(self.weight, gain=1e-8)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        t, b, d = x.shape
        y = torch.addmm(self.bias, self.weight, x.reshape(t, b * d)).view(t, b, d)
        return x + self.norm(y)


class MotionAttention(nn.Module):
    """Softmax match of the latest ``key_len`` frames against the past; returns the weighted
    continuation (B, output_len, D) as displacements from each match's last frame."""

    def __init__(self, dim: int, key_len: int, output_len: int, attention_dim: int):
        super().__init__()
        self.key_len, self.output_len = int(key_len), int(output_len)
        self.query = nn.Sequential(
            nn.Linear(key_len * dim, attention_dim), nn.ReLU(), nn.Linear(attention_dim, attention_dim)
        )
        self.key = nn.Sequential(
            nn.Linear(key_len * dim, attention_dim), nn.ReLU(), nn.Linear(attention_dim, attention_dim)
        )
        self.scale = 1.0 / math.sqrt(attention_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, t, d = x.shape
        m, n = self.key_len, self.output_len
        # windows start at s = 0 .. t - m - n: key x[s:s+m], continuation x[s+m : s+m+n]
        starts = t - m - n + 1
        win = x.unfold(1, m + n, 1)[:, :starts]  # (B, S, D, m + n)
        keys = win[..., :m].transpose(2, 3).reshape(b, starts, m * d)
        cont = win[..., m:] - win[..., m - 1 : m]  # (B, S, D, n): displacement from the key's last frame
        q = self.query(x[:, -m:].reshape(b, m * d))  # (B, A)
        k = self.key(keys)  # (B, S, A)
        w = torch.softmax(torch.einsum("ba,bsa->bs", q, k) * self.scale, dim=1)
        return torch.einsum("bs,bsdn->bnd", w, cont)


class DCTMLPNetwork(nn.Module):
    """The DCT-MLP network (see the module docstring); :class:`~predictors.dct_mlp.forecaster.DCTMLPForecaster`
    and :class:`~predictors.dct_mlp.forecaster.PositionDCTMLPForecaster` run it as forecasters."""

    dct: torch.Tensor  # the (T, T) orthonormal DCT-II, a non-persistent buffer

    def __init__(self, dim: int, config: DCTMLPConfig | None = None):
        super().__init__()
        cfg = config or DCTMLPConfig()
        self.dim, self.config = int(dim), cfg
        self.input_len, self.output_len = cfg.input_len, cfg.output_len
        self.hidden = cfg.blocks  # reported by the forecaster's repr
        # with attention, fc_in folds the guessed track's channels into the D columns, so the
        # blocks cost the same with and without it
        channels_in = self.dim * (2 if cfg.attention else 1)
        self.register_buffer("dct", dct_matrix(cfg.input_len), persistent=False)
        self.attention = (
            MotionAttention(self.dim, cfg.key_len, cfg.output_len, cfg.attention_dim) if cfg.attention else None
        )
        self.fc_in = nn.Linear(channels_in, self.dim)
        self.blocks = nn.Sequential(*[TemporalBlock(cfg.input_len, self.dim) for _ in range(cfg.blocks)])
        self.fc_out = nn.Linear(self.dim, self.dim)
        nn.init.xavier_uniform_(self.fc_out.weight, gain=1e-8)
        nn.init.zeros_(self.fc_out.bias)

    def _fit_length(self, x: torch.Tensor) -> torch.Tensor:
        t = x.shape[1]
        if t >= self.input_len:
            return x[:, t - self.input_len :]
        return torch.cat([x[:, :1].expand(-1, self.input_len - t, -1), x], dim=1)

    def step(self, frames: torch.Tensor) -> torch.Tensor:
        """(B, T, D) observed frames -> (B, output_len, D) the next frames (one forward pass)."""
        return self.core(self._fit_length(frames))

    def core(self, x: torch.Tensor) -> torch.Tensor:
        """:meth:`step` on exactly ``input_len`` frames (B, input_len, D)."""
        last = x[:, -1:]
        channels = [x]
        if self.attention is not None:
            guess = self.attention(x)  # (B, n, D) displacements
            # the guess as a T-frame track: the observed frames' last position, then the guessed path
            track = torch.cat([last.expand(-1, self.input_len - self.output_len, -1), last + guess], dim=1)
            channels.append(track)
        x = torch.cat(channels, dim=-1)
        b, t, c = x.shape
        coeff = torch.mm(self.dct, x.transpose(0, 1).reshape(t, b * c)).view(t, b, c)  # (T, B, C)
        h = self.blocks(self.fc_in(coeff))  # (T, B, D)
        out = torch.mm(self.dct.t(), self.fc_out(h).reshape(t, -1)).view(t, b, self.dim)
        out = out.transpose(0, 1)  # (B, T, D) frames
        return out[:, : self.output_len] + last

    def forward(
        self,
        encoder_frames: torch.Tensor,
        decoder_input: torch.Tensor,
        labels: torch.Tensor | None = None,
        horizon: int = 25,
    ) -> torch.Tensor:
        """The shared generator signature: encoder_frames (B, n-1, D), decoder_input (B, D) (the
        latest frame), labels ignored -> (B, horizon, D). Beyond ``output_len`` the forecast is
        fed back in chunks of ``output_len`` frames."""
        x = torch.cat([encoder_frames, decoder_input[:, None]], dim=1)
        return self.rollout(x, horizon)

    def rollout(self, frames: torch.Tensor, horizon: int, core=None) -> torch.Tensor:
        """(B, n, D) observed frames -> (B, horizon, D), chunks of ``output_len`` fed back.
        ``core``: a stand-in for :meth:`core` (the forecaster's traced copy)."""
        core = self.core if core is None else core
        x = self._fit_length(frames)
        if int(horizon) <= self.output_len:  # one pass (what the envs ask for every step)
            return core(x)[:, : int(horizon)]
        out = []
        made = 0
        while made < int(horizon):
            y = core(x)
            out.append(y)
            made += y.shape[1]
            x = torch.cat([x, y], dim=1)[:, -self.input_len :]
        return torch.cat(out, dim=1)[:, : int(horizon)]

    def traced_core(self) -> Any:
        """A frozen TorchScript trace of :meth:`core` for inference (batch size free), written
        for the fewest operations per block: one graph instead of 48 blocks of Python calls,
        which matters most at batch 1 on CPU (``benchmarks/predictor_speed.py``). Without attention it also works on (B, T, D)
        directly and leaves out the blocks' temporal biases, which the layer norm over the
        columns cancels exactly (a bias per temporal coefficient shifts every column alike)."""
        import torch.nn.functional as F

        net = self

        class _Core(nn.Module):
            def __init__(self):
                super().__init__()
                self.net = net

            def forward(self, x: torch.Tensor) -> torch.Tensor:
                if net.attention is not None:
                    return net.core(x)
                last = x[:, -1:]
                h = F.linear(torch.matmul(net.dct, x), net.fc_in.weight, net.fc_in.bias)
                for blk in cast("list[TemporalBlock]", net.blocks):
                    h = h + F.layer_norm(
                        torch.matmul(blk.weight, h), (net.dim,), blk.norm.weight, blk.norm.bias, blk.norm.eps
                    )
                out = torch.matmul(net.dct.t(), F.linear(h, net.fc_out.weight, net.fc_out.bias))
                return out[:, : net.output_len] + last

        example = torch.zeros(2, self.input_len, self.dim, device=self.dct.device)
        try:
            with torch.no_grad(), warnings.catch_warnings():
                warnings.simplefilter("ignore")  # TorchScript's deprecation notices
                traced = torch.jit.trace(_Core().eval(), (example,), check_trace=False)
                return torch.jit.freeze(traced.eval())
        except Exception:  # a torch without TorchScript: the eager network, same numbers
            return self.core


def build_generator(cfg: DCTMLPConfig, dim: int) -> DCTMLPNetwork:
    return DCTMLPNetwork(dim, cfg)


def get_config(name: str, **overrides) -> DCTMLPConfig:
    if name not in CONFIGS:
        raise ValueError(f"unknown dct_mlp config {name!r}; known: {', '.join(CONFIGS)}")
    cfg = CONFIGS[name]
    return cfg.replace(**overrides) if overrides else cfg
