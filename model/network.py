"""MTCM-AB (Magassouba et al.): LAB, TAB and nCAB attention branches and the perception
branch with its source head.  ``build(cfg)`` wires the parts; no module sees the whole config.

Choices the paper leaves open (documented here, next to the code):
- LAB treats f_l (the concatenated last hidden states of every Bi-LSTM layer) as a 1-D signal
  with one channel; its attention is a sigmoid over a conv of the second conv layer.
- nCAB's attention is spatial (1 x h x w) over the context map; o_c is pooled after masking.
- MTCM (the baseline) is the same network with every attention map fixed to 1.
- Each branch output is projected into the joint space (``embed_dim``) for its hinge loss.
"""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from .config import ModelConfig


def mlp(d_in: int, hidden: int, layers: int, d_out: int, dropout: float,
        norm: str = "batch") -> nn.Sequential:
    """Linear + norm + ReLU blocks.  Batch norm's statistics are per process under DDP on CPU
    (SyncBatchNorm needs GPUs), so "layer" is offered for exact multi-process training."""
    mods, d = [], d_in
    for _ in range(layers):
        nrm = nn.BatchNorm1d(hidden) if norm == "batch" else nn.LayerNorm(hidden)
        mods += [nn.Linear(d, hidden), nrm, nn.ReLU(), nn.Dropout(dropout)]
        d = hidden
    mods.append(nn.Linear(d, d_out))
    return nn.Sequential(*mods)


class LAB(nn.Module):
    """Linguistic attention branch: Bi-LSTM -> f_l -> 1-D convs -> a_l; o_l = a_l * f_l."""

    def __init__(self, text_dim: int, hidden: int, layers: int, channels: int, enabled: bool):
        super().__init__()
        self.lstm = nn.LSTM(text_dim, hidden, layers, batch_first=True, bidirectional=True)
        self.conv1 = nn.Conv1d(1, channels, 5, padding=2)
        self.conv2 = nn.Conv1d(channels, channels, 5, padding=2)
        self.att = nn.Conv1d(channels, 1, 5, padding=2)
        self.enabled = enabled
        self.dim = 2 * layers * hidden

    def forward(self, tokens: torch.Tensor, lengths: torch.Tensor):
        packed = nn.utils.rnn.pack_padded_sequence(tokens, lengths.cpu(), batch_first=True,
                                                   enforce_sorted=False)
        _, (h, _) = self.lstm(packed)  # h: (layers * 2, B, H)
        f_l = h.transpose(0, 1).reshape(tokens.shape[0], -1)  # (B, layers * 2 * H)
        if not self.enabled:
            return f_l, torch.ones_like(f_l)
        x = F.relu(self.conv2(F.relu(self.conv1(f_l.unsqueeze(1)))))  # (B, C, D)
        a_l = torch.sigmoid(self.att(x)).squeeze(1)  # (B, D)
        return a_l * f_l, a_l


class TAB(nn.Module):
    """Target attention branch: f_t -> FC layers -> a_t; o_t = a_t * f_t."""

    def __init__(self, dim: int, hidden: int, enabled: bool):
        super().__init__()
        self.fc1, self.fc2 = nn.Linear(dim, hidden), nn.Linear(hidden, hidden)
        self.att = nn.Linear(hidden, dim)
        self.enabled = enabled

    def forward(self, f_t: torch.Tensor):  # (M, D)
        if not self.enabled:
            return f_t, torch.ones_like(f_t)
        a_t = torch.sigmoid(self.att(F.relu(self.fc2(F.relu(self.fc1(f_t))))))  # (M, D)
        return a_t * f_t, a_t


class NCAB(nn.Module):
    """Neighbouring context attention branch: four 2-D convs + GAP; a_c from the third."""

    def __init__(self, channels: int, hidden: int, enabled: bool):
        super().__init__()
        self.c1 = nn.Conv2d(channels, hidden, 3, padding=1)
        self.c2 = nn.Conv2d(hidden, hidden, 3, padding=1)
        self.c3 = nn.Conv2d(hidden, hidden, 3, padding=1)
        self.att = nn.Conv2d(hidden, 1, 1)
        self.c4 = nn.Conv2d(channels, hidden, 1)
        self.enabled = enabled

    def forward(self, f_c: torch.Tensor):  # (M, C, h, w)
        if self.enabled:
            x = F.relu(self.c3(F.relu(self.c2(F.relu(self.c1(f_c))))))  # (M, hidden, h, w)
            a_c = torch.sigmoid(self.att(x))  # (M, 1, h, w)
        else:
            a_c = torch.ones_like(f_c[:, :1])
        o_c = F.relu(self.c4(a_c * f_c)).mean(dim=(2, 3))  # (M, hidden) after GAP
        return o_c, a_c.squeeze(1)  # a_c: (M, h, w), the visual explanation


class MTCMAB(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        v = cfg.variant
        self.lab = LAB(cfg.text_dim, cfg.lstm_hidden, cfg.lstm_layers, cfg.lab_channels,
                       v in ("lab", "lab+tab", "full"))
        self.tab = TAB(cfg.target_dim, cfg.tab_hidden, v in ("lab+tab", "full"))
        self.ncab = NCAB(cfg.context_channels, cfg.ncab_channels, v == "full")
        self.relation_dim = cfg.relation_dim
        d_vis = cfg.target_dim + cfg.ncab_channels + cfg.relation_dim
        self.visual = mlp(d_vis, cfg.mlp_hidden, cfg.mlp_layers, cfg.embed_dim, cfg.dropout,
                          cfg.norm)
        self.linguistic = mlp(self.lab.dim, cfg.mlp_hidden, cfg.mlp_layers, cfg.embed_dim,
                              cfg.dropout, cfg.norm)
        self.source = mlp(2 * cfg.embed_dim, cfg.mlp_hidden, 1, cfg.n_source_slots, cfg.dropout,
                          cfg.norm)
        # Branch projections into the joint space, for the branch hinge losses.
        self.proj_l = nn.Linear(self.lab.dim, cfg.embed_dim)
        self.proj_t = nn.Linear(cfg.target_dim, cfg.embed_dim)
        self.proj_c = nn.Linear(cfg.ncab_channels, cfg.embed_dim)

    def forward(self, tokens, lengths, f_t, f_c, x_r, owner):
        """tokens (B, T, Dl); f_t (M, Dt), f_c (M, C, h, w), x_r (M, R) for all M candidates of
        the batch; owner (M,) = the sample each candidate belongs to."""
        x_r = x_r[:, : self.relation_dim]  # checkpoints from before the in-source ranks use 10
        o_l, a_l = self.lab(tokens, lengths)  # (B, Dlab)
        o_t, a_t = self.tab(f_t)  # (M, Dt)
        o_c, a_c = self.ncab(f_c)  # (M, Hc), (M, h, w)
        v = F.normalize(self.visual(torch.cat([o_t, o_c, x_r], dim=1)), dim=1)  # (M, E)
        lang = F.normalize(self.linguistic(o_l), dim=1)  # (B, E)
        score = (v * lang[owner]).sum(dim=1)  # (M,) cosine similarity
        src_logits = self.source(torch.cat([v, lang[owner]], dim=1))  # (M, S)
        return {"score": score, "source_logits": src_logits, "v": v, "l": lang,
                "e_l": F.normalize(self.proj_l(o_l), dim=1),
                "e_t": F.normalize(self.proj_t(o_t), dim=1),
                "e_c": F.normalize(self.proj_c(o_c), dim=1),
                "a_l": a_l, "a_t": a_t, "a_c": a_c}


BRANCH_TERMS = {"mtcm": (), "lab": ("l",), "lab+tab": ("l", "t"), "full": ("l", "t", "c")}


def build(cfg: ModelConfig):
    """The network and its loss; a variant without a branch has no loss term for it."""
    from .loss import MTCMLoss
    weights = {k: (w if k in ("p", "src") or k in BRANCH_TERMS[cfg.variant] else 0.0)
               for k, w in cfg.weights.items()}
    return MTCMAB(cfg), MTCMLoss(weights, cfg.margin, cfg.branch_loss)
