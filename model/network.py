"""PVRED (Wang et al., TIP 2021) in PyTorch, written from the paper's equations.

Symbols: x_t pose (exp maps of all joints, D numbers), v_t velocity, p_t position embedding
(Eq. 7, dimension D), h_t the GRU state (Eq. 8). Encoder and decoder share one cell. The decoder
predicts a velocity from h_t (Eq. 9, with dropout on h_t) and adds it to x_t; it is fed its own
prediction x_{t+1} and the velocity v_{t+1} = x_{t+1} - x_t at every step (Algorithm 1, line 11).
Switches: use_velocity (VEL), use_position (POS); QT is a property of the loss (model/losses.py).
All three off is the residual GRU of Martinez et al.
"""
import numpy as np
import torch
from torch import nn

from pvred_blender.core.engine import position_embedding
from pvred_blender.core.errors import PVREDError


class PaperGRUCell(nn.Module):
    """Eq. 8: the reset gate is applied to h_{t-1} before W^h (Cho et al.'s GRU, not cuDNN's).

    The input weights U = [U_x, U_v, U_p] act on the concatenated [x, v, p]; gate order z, r, h.
    """

    def __init__(self, input_size, hidden_size):
        super().__init__()
        self.hidden_size = hidden_size
        self.input_weights = nn.Linear(input_size, 3 * hidden_size)            # U^z, U^r, U^h (+ biases)
        self.gate_weights = nn.Linear(hidden_size, 2 * hidden_size, bias=False)  # W^z, W^r
        self.candidate_weights = nn.Linear(hidden_size, hidden_size, bias=False)  # W^h
        bound = hidden_size ** -0.5
        for p in self.parameters():
            nn.init.uniform_(p, -bound, bound)

    def step(self, projected_input, h):
        """One step given U [x; v; p] + b (precomputed, so the encoder does one big matmul)."""
        H = self.hidden_size
        zr = torch.sigmoid(projected_input[..., :2 * H] + self.gate_weights(h))
        z, r = zr[..., :H], zr[..., H:]
        candidate = torch.tanh(projected_input[..., 2 * H:] + self.candidate_weights(r * h))
        return (1.0 - z) * h + z * candidate

    def forward(self, inputs, h):
        return self.step(self.input_weights(inputs), h)


class PVRED(nn.Module):
    def __init__(self, pose_dim, hidden_size=1024, use_velocity=True, use_position=True,
                 dropout=0.2, observed_length=50, active_mask=None,
                 velocity_input_scale=1.0, velocity_output_scale=1.0):
        super().__init__()
        self.pose_dim = pose_dim
        self.hidden_size = hidden_size
        self.use_velocity = use_velocity
        self.use_position = use_position
        self.observed_length = observed_length
        input_size = pose_dim * (1 + int(use_velocity) + int(use_position))
        self.cell = PaperGRUCell(input_size, hidden_size)
        self.velocity_out = nn.Linear(hidden_size, pose_dim)  # W, b of Eq. 9
        self.dropout = nn.Dropout(dropout)
        if active_mask is None:
            mask = torch.ones(pose_dim)
        else:
            mask = torch.as_tensor(np.asarray(active_mask), dtype=torch.float32)
        self.register_buffer("active_mask", mask)
        # Training-time reparametrisation, folded into the weights on export (paper_state_dict), so
        # the model file holds Eq. 8-9 exactly: U_v = s_in * U_v' and [W, b] = s_out * [W', b'].
        # Per-frame velocities are ~0.01 rad against exp maps of ~1 rad; Adam moves every weight by
        # about lr per step whatever its scale, so unscaled the velocity pathway learns slowly.
        for name, value in (("velocity input", velocity_input_scale), ("velocity output", velocity_output_scale)):
            if not (np.isfinite(value) and value > 0):
                raise PVREDError(f"the {name} scale must be a positive number, got {value!r}")
        self.velocity_input_scale = float(velocity_input_scale)
        self.velocity_output_scale = float(velocity_output_scale)

    def config(self):
        return {"pose_dim": self.pose_dim, "hidden_size": self.hidden_size,
                "use_velocity": self.use_velocity, "use_position": self.use_position,
                "dropout": self.dropout.p, "observed_length": self.observed_length}

    def _rescaled(self, state, power):
        """state with U_v times s_in**power and W, b times s_out**power (+1 folds, -1 unfolds)."""
        state = {k: v.detach().clone() for k, v in state.items()}
        if self.use_velocity:  # inputs are [x, v, p]: U_v is the second block of columns
            state["cell.input_weights.weight"][:, self.pose_dim:2 * self.pose_dim] *= self.velocity_input_scale ** power
        for k in ("velocity_out.weight", "velocity_out.bias"):
            state[k] *= self.velocity_output_scale ** power
        return state

    def paper_state_dict(self):
        """The weights of Eq. 8-9 with the training-time scales folded in (what a model file holds)."""
        return self._rescaled(self.state_dict(), 1)

    def load_paper_state_dict(self, state):
        """Inverse of paper_state_dict: a model file's weights into this (scaled) module."""
        self.load_state_dict(self._rescaled(state, -1))

    def _positions(self, n_observed, n_future, like):
        """Eq. 7 rows for every frame. Time stamps are 1-based and aligned so that the last
        observed frame has t = observed_length (the training layout) for any n_observed."""
        first = self.observed_length - n_observed + 1
        table = position_embedding(np.arange(first, first + n_observed + n_future), self.pose_dim)
        return torch.as_tensor(table, dtype=like.dtype, device=like.device)

    @staticmethod
    def _encoder_steps(projected):
        """unbind, not projected[:, t]: indexing in a loop makes backward build one zero-filled
        full-size gradient per step (bench/train_bench.py --before: 2.7x slower at hidden 512)."""
        return projected.unbind(1)

    def _step_inputs(self, x, v, p):
        parts = [x]
        if self.use_velocity:
            parts.append(v * self.velocity_input_scale)
        if self.use_position:
            parts.append(p.expand(x.shape[0], -1) if p.dim() == 1 else p.expand(x.shape[0], -1, -1))
        return torch.cat(parts, dim=-1)

    def forward(self, observed, n_future):
        """observed: (B, n, D) exp maps x_1..x_n; returns predictions x_{n+1}..x_{n+m}, (B, m, D)."""
        B, n, D = observed.shape
        pos = self._positions(n, n_future, observed)
        velocity = torch.cat([torch.zeros_like(observed[:, :1]), observed[:, 1:] - observed[:, :-1]], dim=1)
        h = observed.new_zeros(B, self.hidden_size)
        # Encoder, t = 1 .. n-1 (Algorithm 1 lines 3-5): input projections in one matmul.
        if n > 1:
            projected = self.cell.input_weights(self._step_inputs(observed[:, :-1], velocity[:, :-1], pos[:n - 1]))
            for step_input in self._encoder_steps(projected):
                h = self.cell.step(step_input, h)
        # Decoder, t = n .. n+m-1 (lines 7-12): starts from the last observed frame x_n.
        x, v = observed[:, -1], velocity[:, -1]
        outputs = []
        for p in pos[n - 1:n - 1 + n_future].unbind(0):
            h = self.cell(self._step_inputs(x, v, p), h)
            v = self.velocity_out(self.dropout(h)) * (self.velocity_output_scale * self.active_mask)  # Eq. 9
            x = x + v
            outputs.append(x)
        return torch.stack(outputs, dim=1)
