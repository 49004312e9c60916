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
from .kin import KinComparison
from .relations import GEOM, LandmarkRelation, geometry, padded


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


class RelationHead(nn.Module):
    """What scoring candidates one at a time cannot see: the landmark ("left of the red ball")
    and comparisons among objects of the described kind ("the biggest cup", "the leftmost").
    Not in the paper (choice documented here): two language queries attend over the other
    candidates of the same image (keys from f_t and x_r, a cheap linear map, so it runs on every
    candidate while the heavy branches run on the mined ones); each candidate gets the attended
    geometry of the others relative to itself, and an MLP of that and the instruction gives an
    additive score in (-1, 1) (tanh: unbounded, it let the hinge terms run away, measured loss
    165 in the second epoch).  Softmax over other candidates only; a lone candidate gets zeros.
    Returns that score and, per candidate, the log-probability the landmark query gives it
    among all of its image's candidates, which J_lm supervises (``landmark_attention``)."""

    GEOM = GEOM

    def __init__(self, target_dim: int, relation_dim: int, lang_dim: int, key_dim: int = 64,
                 hidden: int = 64):
        super().__init__()
        self.key = nn.Linear(target_dim + relation_dim, key_dim)
        self.query = nn.Linear(lang_dim, 2 * key_dim)
        self.out = nn.Sequential(nn.Linear(2 * self.GEOM + lang_dim, hidden), nn.ReLU(),
                                 nn.Linear(hidden, 1))
        self.key_dim = key_dim

    geometry = staticmethod(geometry)

    def forward(self, f_t, x_r, owner, lang):
        B, N, pos = padded(owner)
        M, K = len(owner), self.key_dim
        k = self.key(torch.cat([f_t, x_r], dim=1))  # (M, K)
        q = self.query(lang).view(B, 2, K)  # (B, 2, K): landmark query, like-object query
        kp = k.new_zeros(B, N, K)
        kp[owner, pos] = k
        box = x_r.new_zeros(B, N, 4)
        box[owner, pos] = x_r[:, :4]
        valid = torch.zeros(B, N, dtype=torch.bool)
        valid[owner, pos] = True
        logits = torch.einsum("bnk,bhk->bhn", kp, q) / K ** 0.5  # (B, 2, N)
        other = valid[:, None, :] & ~torch.eye(N, dtype=torch.bool)[None]  # (B, N_i, N_j)
        logits = logits[:, :, None, :].expand(B, 2, N, N).masked_fill(~other[:, None], -1e9)
        w = torch.softmax(logits, dim=-1) * other[:, None]  # (B, 2, N_i, N_j); lone -> 0
        g = torch.einsum("bhij,bijg->bihg", w, self.geometry(box))  # (B, N, 2, G)
        rel = g.reshape(B, N, 2 * self.GEOM)[owner, pos]  # (M, 2G)
        bonus = torch.tanh(self.out(torch.cat([rel, lang[owner]], dim=1))).squeeze(1)  # (M,)
        # Where the landmark query looks, over all of the image's candidates: what J_lm
        # supervises (loss.MTCMLoss.loss_lm).  The target is left in: J_lm names only others.
        look = torch.einsum("bnk,bk->bn", kp, q[:, 0]) / K ** 0.5  # (B, N)
        look = torch.log_softmax(look.masked_fill(~valid, -1e9), dim=1)[owner, pos]  # (M,)
        return bonus, look


class MTCMAB(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        v = cfg.variant
        self.lab = LAB(cfg.text_dim, cfg.lstm_hidden, cfg.lstm_layers, cfg.lab_channels,
                       v in ("lab", "lab+tab", "full"))
        self.tab = TAB(cfg.target_dim, cfg.tab_hidden, v in ("lab+tab", "full"))
        self.ncab = NCAB(cfg.context_channels, cfg.ncab_channels, v == "full")
        self.relation_dim, self.target_dim = cfg.relation_dim, cfg.target_dim
        self.drop_in = nn.Dropout(cfg.input_dropout)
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
        # J_lsrc: the source from l alone.  J_src cannot teach l the source: x_r tells v which
        # source holds each candidate, so the source head reads it off v (measured: a linear
        # probe found the named box in l 25 % of the time, which is chance; loss.loss_lsrc).
        self.lang_source = (nn.Linear(cfg.embed_dim, cfg.n_source_slots)
                            if cfg.language_source else None)
        self.relation_language = cfg.relation_language
        lang_dim = self.lab.dim if cfg.relation_language == "o_l" else cfg.embed_dim
        self.relation = (RelationHead(cfg.target_dim, cfg.relation_dim, lang_dim)
                         if cfg.relation_head else None)
        self.landmark_relation = (LandmarkRelation(cfg.text_dim, cfg.embed_dim,
                                                   self_match=cfg.negation_relation)
                                  if cfg.landmark_relation else None)
        self.kin = KinComparison(cfg.text_dim, cfg.embed_dim) if cfg.kin_comparison else None

    def language(self, tokens, lengths):
        o_l, a_l = self.lab(tokens, lengths)  # (B, Dlab)
        return F.normalize(self.linguistic(self.drop_in(o_l)), dim=1), o_l, a_l  # l: (B, E)

    def encode_candidates(self, f_t, f_c, x_r) -> dict:
        """The part of the forward that reads no language: TAB, nCAB and the visual MLP, for
        every row of f_t (M, Dt), f_c (M, C, h, w), x_r (M, R).  In eval mode it depends on the
        image and its boxes only, so ``Predictor`` runs it once per scene and hands it back to
        ``forward`` as ``candidates``.  Training calls it from ``forward`` where those branches
        always ran: after the language, so that dropout draws in the same order."""
        x_r, f_t = x_r[:, : self.relation_dim], f_t[:, : self.target_dim]
        o_t, a_t = self.tab(f_t)  # (M, Dt)
        o_c, a_c = self.ncab(f_c)  # (M, Hc), (M, h, w)
        vis_in = torch.cat([self.drop_in(o_t), self.drop_in(o_c), x_r], dim=1)
        return {"v": F.normalize(self.visual(vis_in), dim=1),  # (M, E)
                "e_t": F.normalize(self.proj_t(o_t), dim=1),
                "e_c": F.normalize(self.proj_c(o_c), dim=1), "a_t": a_t, "a_c": a_c}

    def forward(self, tokens, lengths, f_t, f_c, x_r, owner, keep=None, neg_tokens=None,
                neg_lengths=None, keys=None, candidates=None):
        """tokens (B, T, Dl); f_t (M, Dt), f_c (M, C, h, w), x_r (M, R) for all M candidates of
        the batch; owner (M,) = the sample each candidate belongs to.  ``keep`` (sorted indices):
        the candidates to score; the relation head still sees all of them, the other branches
        run on the kept ones only (training's mined sub-batch).  ``neg_tokens`` (B, T', Dl):
        one other instruction of each sample's image, embedded as ``l_neg`` for J_p.
        ``keys`` (M, E): v of every candidate (the mining pass's), which the landmark relation
        looks up the landmark in; without ``keep`` this pass's own v serves.  ``candidates``:
        ``encode_candidates`` of these f_t, f_c, x_r, computed before (eval mode, no ``keep``);
        f_c is then not read."""
        if candidates is not None and (self.training or keep is not None):
            raise ValueError("candidates computed beforehand hold only in eval mode, without keep: "
                             "training's dropout, batch statistics and mined subsets differ")
        x_r = x_r[:, : self.relation_dim]  # checkpoints from before the in-source ranks use 10
        f_t = f_t[:, : self.target_dim]  # and those from before the colour histogram 1280
        B, l_neg = tokens.shape[0], None
        if neg_tokens is not None:  # one pass, so batch norm sees both as one batch
            T = max(tokens.shape[1], neg_tokens.shape[1])
            pad = lambda x: F.pad(x, (0, 0, 0, T - x.shape[1]))  # noqa: E731  (B, T, Dl)
            both, o_both, a_both = self.language(torch.cat([pad(tokens), pad(neg_tokens)]),
                                                 torch.cat([lengths, neg_lengths]))
            lang, l_neg, o_l, a_l = both[:B], both[B:], o_both[:B], a_both[:B]  # (B, E) ...
        else:
            lang, o_l, a_l = self.language(tokens, lengths)  # (B, E), (B, Dlab)
        bonus, out = 0.0, {}
        if self.relation is not None:
            # o_l without its gradient: J_lm back through LAB cost `full` 5.9 points of test
            # top-1 at 5 epochs (63.5 % against 69.4 % detached; benchmarks/results/model-experiments.md), pulling LAB off the
            # target.  (The head before J_lm read l, with its gradient: relation_language "l".)
            words = o_l.detach() if self.relation_language == "o_l" else lang
            bonus, out["landmark_logp"] = self.relation(f_t, x_r, owner, words)  # (M,), (M,)
        box_all, owner_all = x_r[:, :4], owner
        if keep is not None:
            f_t, f_c, x_r, owner = f_t[keep], f_c[keep], x_r[keep], owner[keep]
            bonus = bonus[keep] if self.relation is not None else bonus
        cand = self.encode_candidates(f_t, f_c, x_r) if candidates is None else candidates
        v = cand["v"]  # (M, E)
        if self.landmark_relation is not None or self.kin is not None:
            if keys is None and keep is not None:
                raise ValueError("the landmark relation or kin comparison needs keys: v of "
                                 "every candidate")
            keys = v.detach() if keys is None else keys
        if self.landmark_relation is not None:
            logit, out["landmark_logp"] = self.landmark_relation(keys, box_all, owner_all,
                                                                 tokens, lengths)  # (M,), (M,)
            out["relation_logit"] = logit
            bonus = bonus + self.landmark_relation.bonus(logit if keep is None else logit[keep])
        if self.kin is not None:
            logit, out["kin_logit"] = self.kin(keys, box_all, owner_all, tokens, lengths)
            out["compare_logit"] = logit  # (M,) over every candidate, as kin_logit
            bonus = bonus + self.kin.bonus(logit if keep is None else logit[keep])
        score = (v * lang[owner]).sum(dim=1) + bonus  # (M,) cosine similarity (+ relations)
        src_logits = self.source(torch.cat([v, lang[owner]], dim=1))  # (M, S)
        if l_neg is not None:
            out["l_neg"] = l_neg
        if self.lang_source is not None:
            out["lang_source_logits"] = self.lang_source(lang)  # (B, S)
        return {**out, "score": score, "source_logits": src_logits, "v": v, "l": lang,
                "e_l": F.normalize(self.proj_l(o_l), dim=1), "e_t": cand["e_t"],
                "e_c": cand["e_c"], "a_l": a_l, "a_t": cand["a_t"], "a_c": cand["a_c"]}


BRANCH_TERMS = {"mtcm": (), "lab": ("l",), "lab+tab": ("l", "t"), "full": ("l", "t", "c")}


def build(cfg: ModelConfig):
    """The network and its loss; a variant without a branch has no loss term for it."""
    from .loss import MTCMLoss
    weights = {k: (w if k in ("p", "src") or k in BRANCH_TERMS[cfg.variant] else 0.0)
               for k, w in cfg.weights.items()}
    weights["lsrc"] = cfg.language_source
    weights["lm"] = cfg.landmark_attention
    weights["rel"] = cfg.landmark_relation
    weights["kin"] = weights["cmp"] = cfg.kin_comparison
    return MTCMAB(cfg), MTCMLoss(weights, cfg.margin, cfg.branch_loss, cfg.negative_k,
                                 cfg.kin_position_weight)
