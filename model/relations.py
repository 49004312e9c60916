"""Landmark relations grounded in the model's own object embeddings (not in the paper).

Where the errors are: with `full` at 82.6 % on ds1000's test split (best run, README), 79 of
its 210 errors were instructions with a landmark ("the tube close to the blue tube"), and
most of those chose an object of the right category but the wrong one of its kind, often the
landmark itself.  Scoring one candidate at a time cannot settle them.  The first relation head
(``network.RelationHead``) had to learn both what the landmark is and what "left of" means
from the ranking loss alone, and did neither (README).  This one is told both, by the frame
the generator wrote for each templated instruction:

- the landmark query lives in the joint space and its keys are the candidates' visual
  embeddings v, detached: v is what the ranking terms train to match descriptions, so finding
  "the blue tube" is the task the model already does well; J_lm supervises the query;
- the relation is a per-candidate logit from the landmark's attended geometry relative to the
  candidate and the instruction's relation phrase, supervised by J_rel with the scene graph's own predicate
  (``data.relation_holds``: exactly what the generator meant by "left of", "near", ...);
- it adds ``alpha * sigmoid(logit)`` to the score, alpha learned and the logit detached (only
  J_rel says what the relation is): candidates that fail the relation lose up to alpha.  A frame without a relation teaches "every candidate holds", so
  the bonus is the same for all and ranks nothing.
"""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F


def padded(owner: torch.Tensor):
    """Slot of every candidate in a (B, N) layout: candidates of a sample are contiguous and in
    order (``data.collate``), so its index within the sample is its offset from the first."""
    B = int(owner.max()) + 1
    counts = torch.bincount(owner, minlength=B)  # (B,)
    start = torch.cumsum(counts, 0) - counts
    return B, int(counts.max()), torch.arange(len(owner)) - start[owner]  # within-sample index


def geometry(box: torch.Tensor) -> torch.Tensor:
    """box (B, N, 4) = cx, cy, w, h (image fractions) -> (B, N, N, 7): j relative to i."""
    c, area = box[..., :2], (box[..., 2] * box[..., 3]).clamp_min(1e-6)
    d = c[:, None, :, :] - c[:, :, None, :]  # (B, N, N, 2): centre of j minus centre of i
    dist = d.norm(dim=-1, keepdim=True)
    dlog = (area.log()[:, None, :] - area.log()[:, :, None]).unsqueeze(-1)
    return torch.cat([d, dist, dlog, (d > 0).to(d.dtype), (dlog > 0).to(d.dtype)], dim=-1)


GEOM = 7


class LandmarkRelation(nn.Module):
    """Reads the instruction with its own small Bi-LSTM over the token embeddings, pooled by
    three learned attentions: the landmark's description, the target's kind (what "leftmost"
    and "the large one" compare within), and the comparison words themselves.  Not LAB's o_l:
    detached (J_lm through LAB cost `full` 5.9 points, README), o_l did not carry the relation
    (measured, ds1000, full, 5 epochs: J_rel stayed at 0.35, and the logit was positive on
    39 % of the candidates of relation frames, where 13 % hold)."""

    def __init__(self, text_dim: int, embed_dim: int, relation_dim: int, hidden: int = 64):
        super().__init__()
        self.reader = nn.LSTM(text_dim, hidden, batch_first=True, bidirectional=True)
        self.pool = nn.Linear(2 * hidden, 3)  # per token: landmark, kind, comparison weights
        self.queries = nn.ModuleList(  # the landmark's description, the kind's
            nn.Sequential(nn.Linear(2 * hidden, hidden * 4), nn.ReLU(),
                          nn.Linear(hidden * 4, embed_dim)) for _ in range(2))
        # Cosines lie in [-1, 1]; a softmax over them needs a sharper scale to pick one object.
        self.log_scale = nn.Parameter(torch.tensor([2.3, 2.3]))  # e^2.3 = 10
        # Its own x_r too: "in the middle" and "the large one" need its place and size.
        self.relation = nn.Sequential(nn.Linear(2 * GEOM + relation_dim + 2 * hidden, hidden),
                                      nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                                      nn.Linear(hidden, 1))
        self.alpha = nn.Parameter(torch.tensor(-0.43))  # softplus(-0.43) = 0.5

    def read(self, tokens, lengths):
        """tokens (B, T, Dl) -> the landmark's, the kind's and the comparison's phrase,
        (B, 3, 2H)."""
        packed = nn.utils.rnn.pack_padded_sequence(tokens, lengths.cpu(), batch_first=True,
                                                   enforce_sorted=False)
        h, _ = nn.utils.rnn.pad_packed_sequence(self.reader(packed)[0], batch_first=True,
                                                total_length=tokens.shape[1])  # (B, T, 2H)
        pad = torch.arange(tokens.shape[1])[None, :] >= lengths[:, None]  # (B, T)
        att = torch.softmax(self.pool(h).masked_fill(pad[..., None], -1e9), dim=1)  # (B, T, 3)
        return torch.einsum("bth,btk->bkh", h, att)  # (B, 3, 2H)

    def forward(self, keys, x_r, owner, tokens, lengths):
        """keys (M, E): v of every candidate, detached; x_r (M, R); owner (M,); tokens
        (B, T, Dl), lengths (B,): the instruction.  Returns per candidate: the comparison logit
        (M,), and the log-probabilities (M, 2) that the landmark and the kind query give it
        among its image's candidates."""
        B, N, pos = padded(owner)
        E = keys.shape[1]
        phrases = self.read(tokens, lengths)  # (B, 3, 2H)
        q = torch.stack([f(phrases[:, n]) for n, f in enumerate(self.queries)], 1)  # (B, 2, E)
        q = F.normalize(q, dim=-1)
        kp = keys.new_zeros(B, N, E)
        kp[owner, pos] = keys
        bp = x_r.new_zeros(B, N, 4)
        bp[owner, pos] = x_r[:, :4]
        valid = torch.zeros(B, N, dtype=torch.bool)
        valid[owner, pos] = True
        sim = torch.einsum("bne,bqe->bqn", kp, q) * self.log_scale.exp()[None, :, None]
        look = torch.log_softmax(sim.masked_fill(~valid[:, None], -1e9), dim=2)  # (B, 2, N)
        other = valid[:, None, :] & ~torch.eye(N, dtype=torch.bool)[None]  # (B, N_i, N_j)
        w = sim[:, :, None, :].expand(B, 2, N, N).masked_fill(~other[:, None], -1e9)
        w = torch.softmax(w, dim=-1) * other[:, None]  # (B, 2, N_i, N_j); lone: nothing
        g = torch.einsum("bqij,bijg->biqg", w, geometry(bp)).reshape(B, N, 2 * GEOM)
        feats = torch.cat([g[owner, pos], x_r, phrases[:, 2][owner]], dim=1)
        logit = self.relation(feats).squeeze(1)  # (M,)
        return logit, look[owner, :, pos]  # (M,), (M, 2)

    def bonus(self, logit: torch.Tensor) -> torch.Tensor:
        """(M,) in (0, alpha).  The logit is detached: the ranking terms may only weigh the
        relation's answer (alpha), not change it.  With its gradient they used it as one more
        free score, against J_rel: on ds1000 (full, 5 epochs) J_rel stayed at 0.35, worse than
        a guess from the frame alone, and its sign agreed with the predicate on 48 % of the
        candidates of the landmark test instructions (benchmarks/probe_landmarks.py)."""
        return F.softplus(self.alpha) * torch.sigmoid(logit.detach())
