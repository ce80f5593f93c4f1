"""The actor network of the learned pursuers and its fixed input modules.

``make_actor`` builds the tanh-bounded MLP that MADDPG (and other trainers) train and
that the learned policies run at execution; ``observation_scale`` gives its fixed input
factors and ``range_features`` the optional range / closing-speed inputs. torch is
imported only inside the functions, so importing this module does not need it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pursuit_env.view import obs_size, obstacle_entry, robot_entry


def observation_scale(
    n_pursuers: int,
    n_obstacle_obs: int,
    speed: float,
    accel: float,
    length: float,
    obstacle_length: float | None = None,
) -> np.ndarray:
    """Per-entry factors that bring ``encode`` vectors to order one (see ``pursuit_env.view``).

    Velocities are divided by ``speed`` [m/s], accelerations by ``accel`` [m/s^2],
    positions and offsets by ``length`` [m], the offsets to the nearest obstacle points
    by ``obstacle_length`` [m] (default ``length``; a short one makes a near wall stand
    out); obstacle flags stay 1.
    """
    ol = length if obstacle_length is None else obstacle_length
    n, k = n_pursuers, n_obstacle_obs
    s = np.empty(obs_size(n, k), np.float32)
    s[0:2], s[2:4], s[4:6] = 1 / speed, 1 / accel, 1 / length
    for j in range(n):
        e = robot_entry(j)
        s[e : e + 2] = 1 / length
        s[e + 2 : e + 4] = 1 / speed
    for j in range(k):
        e = obstacle_entry(n, j)
        s[e : e + 2] = 1 / ol
        s[e + 2] = 1.0
    return s


def make_actor(
    obs_dim: int,
    hidden: int = 64,
    scale: Any = None,
    features: tuple[int, int] | None = None,
) -> Any:
    """The actor: obs -> hidden -> hidden -> 2, tanh-bounded (torch.nn.Module).

    With ``scale`` (a length-``obs_dim`` vector, see ``observation_scale``) the input
    is first multiplied by it (a fixed buffer, saved in the state dict). With
    ``features = (n_pursuers, n_obstacle_obs)`` the (scaled) input is then extended by
    ``range_features`` (no parameters).
    """
    from torch import nn

    layers: list[Any] = []
    if scale is not None:
        layers.append(_scale_module(_tensor(scale)))
    width = obs_dim
    if features is not None:
        layers.append(range_features(*features))
        width += n_range_features(*features)
    return nn.Sequential(
        *layers,
        nn.Linear(width, hidden),
        nn.ReLU(),
        nn.Linear(hidden, hidden),
        nn.ReLU(),
        nn.Linear(hidden, 2),
        nn.Tanh(),
    )


def forward_rows(net: Any, x: Any) -> Any:
    """``net(x)`` for a ``make_actor`` network, each row computed as if it were alone.

    A torch ``Linear`` on a batch runs a matrix product whose summation order depends on
    the batch's size, so row i of ``net(x)`` may differ in its last bits from ``net(x[i:i +
    1])``. Here every ``Linear`` is an elementwise product summed over the input
    features, an order that is the same for every row whatever the batch; the other
    layers are elementwise or per row already. So one call on the rows of many robots
    gives the numbers each robot's own call gives, bit for bit (what ``act_many`` of the
    learned policies promises; ``tests/agents/test_act_many.py``). Equal to ``net(x)``
    to float32 rounding.
    """
    from torch import nn

    for layer in net:
        if isinstance(layer, nn.Linear):
            x = (x.unsqueeze(-2) * layer.weight).sum(-1)
            if layer.bias is not None:
                x = x + layer.bias
        else:
            x = layer(x)
    return x


def _tensor(x: Any) -> Any:
    import torch

    return torch.as_tensor(np.asarray(x, np.float32))


def n_range_features(n_pursuers: int, n_obstacle_obs: int) -> int:
    """How many entries ``range_features`` appends: two per other robot and per obstacle slot."""
    return 2 * (n_pursuers + n_obstacle_obs)


def range_features(n_pursuers: int, n_obstacle_obs: int) -> Any:
    """A module appending each offset's length and approach speed to an observation.

    For every other robot (in the observation's order) and every obstacle slot of the
    ``pursuit_env.view`` layout, the length of the offset (the range, in the units the
    input is scaled to: m / length) and the speed at which that range is closing
    (positive when approaching; the own velocity for obstacles, the relative velocity
    for robots; in the velocity's units). An empty obstacle slot gives 0 and 0. A
    range is a norm, which a small ReLU network can only approximate piecewise; near
    a wall or a teammate the piecewise approximation is where contacts come from, so
    the ranges are handed to it. Fixed arithmetic, no parameters, nothing in the
    state dict.
    """
    import torch
    from torch import nn

    n, k = n_pursuers, n_obstacle_obs
    off, vel, sign = [], [], []
    for j in range(n):  # other robots: offset, then relative velocity
        off.append([robot_entry(j), robot_entry(j) + 1])
        vel.append([robot_entry(j) + 2, robot_entry(j) + 3])
        sign.append(-1.0)  # o' = v_rel: the range closes at -o . v_rel / |o|
    for j in range(k):  # obstacle slots: the offset; the own velocity is at 0
        off.append([obstacle_entry(n, j), obstacle_entry(n, j) + 1])
        vel.append([0, 1])
        sign.append(1.0)  # a static point: o' = -v, the range closes at o . v / |o|

    class RangeFeatures(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.register_buffer("off", torch.tensor(off), persistent=False)
            self.register_buffer("vel", torch.tensor(vel), persistent=False)
            self.register_buffer("sign", torch.tensor(sign), persistent=False)

        def forward(self, x: Any) -> Any:
            o = x[..., self.off]  # (..., F, 2)
            w = x[..., self.vel] * self.sign[:, None]
            r = torch.sqrt((o * o).sum(-1) + 1e-12)
            closing = (o * w).sum(-1) / (r + 1e-6)
            return torch.cat([x, r, closing], dim=-1)

    return RangeFeatures()


def _scale_module(scale: Any) -> Any:
    """A fixed elementwise input scaling as a torch module (torch imported lazily)."""
    from torch import nn

    class Scale(nn.Module):
        def __init__(self, s: Any) -> None:
            super().__init__()
            self.register_buffer("scale", s)

        def forward(self, x: Any) -> Any:
            return x * self.scale

    return Scale(scale)
