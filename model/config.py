"""Model settings: one dataclass, two presets.  Each default says why it is what it is."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

VARIANTS = ("mtcm", "lab", "lab+tab", "full")
LR_SCHEDULES = ("constant", "cosine")


# The dtypes the text encoder can run in (model/encoders.py); float32 is what features are made in.
TEXT_PRECISIONS = ("float32", "bfloat16")


@dataclass(frozen=True)
class ModelConfig:
    variant: str = "full"  # mtcm = no attention branches; the paper's ablation adds LAB, TAB, nCAB
    text_dim: int = 384  # all-MiniLM-L6-v2 token embeddings
    target_dim: int = 1344  # EfficientNet-Lite0 final features, pooled (1280) + colour (64)
    context_channels: int = 112  # EfficientNet-Lite0 block 10: an inner block, as nCAB wants
    context_size: int = 8  # its spatial map for a 128 px context crop
    relation_dim: int = 22  # see features.relation_vector (13 before the source slot)
    lstm_hidden: int = 128  # paper: 1024; 128 trains in minutes on 2 cores
    lstm_layers: int = 2  # paper: 3
    lab_channels: int = 8  # paper: [1x1024x6] x 4 conv layers
    tab_hidden: int = 256  # paper: [2048] x 5 FC layers
    ncab_channels: int = 32  # paper: [10x10x512] x 3 conv layers; 32 keeps an epoch in minutes
    mlp_hidden: int = 256  # paper: [1024] x 3 with batch norm + ReLU
    mlp_layers: int = 2  # paper: 3
    embed_dim: int = 128  # joint space where the cosine similarity is taken; 256 (--embed-dim):
    # +1.35 points test top-1 over seeds 0-2 of full, paired p = 0.09, so not the default yet
    n_source_slots: int = 9  # features.N_SOURCE_SLOTS: tl, tr, bl, br + 5 furniture by rank
    norm: str = "batch"  # the paper's batch norm; "layer" makes multi-process training exact
    dropout: float = 0.1
    relation_head: bool = False  # network.RelationHead: not in the paper, so off by default;
    # measured +0.8 points val top-1 at 4 epochs (0.605 vs 0.597, one seed: within noise)
    relation_language: str = "o_l"  # what the relation head's queries read: LAB's output o_l
    # (detached, network.MTCMAB.forward), which holds the whole instruction, or l ("l", before
    # J_lm), which is trained to match the target and need not say what the landmark is; with
    # J_lm (weight 1) on l, full fell to val 0.457 at epoch 3 against 0.606 without the head.
    # The relation_head figures above were measured on l
    language_source: float = 1.0  # weight of J_lsrc, the source from the instruction alone
    # (loss.MTCMLoss.loss_lsrc; 0 = the paper's five terms).  full, seed 0, 5 epochs on ds1000:
    # test top-1 0.708 against 0.656; the object chosen lies in the source the instruction names
    # 98 % of the time against 72 % (mtcm eval).  Weights 0.1, 0.3 did not learn it in 5 epochs
    landmark_attention: float = 0.0  # weight of J_lm (loss.MTCMLoss.loss_lm), which shows the
    # relation head's landmark query the objects a templated instruction's frame names as its
    # landmarks; needs relation_head or landmark_relation.  Unsupervised, the query looked at a
    # landmark 6 % of the time on ds1000's landmark test instructions, below chance (8 %; full,
    # seed 0, 5 epochs); at 0.3 it does 37 %, but landmark top-1 54.6 % against 52.5 %, test
    # 69.4 % against 70.7 % without the head (benchmarks/probes/probe_landmarks.py, docs/model.md), so it is
    # off by default; with landmark_relation it is used at 1 (the measured runs)
    landmark_relation: float = 0.0  # weight of J_rel (loss.MTCMLoss.loss_rel); > 0 adds
    # relations.LandmarkRelation, whose landmark query looks the landmark up in the candidates'
    # v and whose relation logit the scene graph's predicate supervises.  With
    # landmark_attention 1, full, 5 epochs on ds1000: test top-1 73.7, 73.2, 72.4 over seeds
    # 0-2 against 70.7, 70.6, 70.5 (paired p = 0.018), landmarks 66.7 against 54.0 (benchmarks/results/model-experiments.md).
    # Off by default: it is not in the paper, and it learns only from templated frames
    negation_relation: bool = False  # negation frames ("the lego brick that is not black")
    # teach the landmark relation too: the objects of the kind with the excluded colour are
    # J_lm's landmarks, and J_rel's label is "is not one of them"; the relation then also sees
    # the candidate's own cosine to the landmark query (relations.LandmarkRelation.self_match).
    # Negation was the lowest-scoring tag (ds1000x6, LAB, seed 0: 61.0 % of 326, most errors
    # choosing an object of the excluded colour).  Needs landmark_relation.  Off by default:
    # not in the paper; full, 5 epochs on ds1000, seeds 0-3: the relation's AUC on negations
    # 0.96-0.98 against about 0.5, top-1 on them +8.9 points, the total +0.17 (p = 0.74; benchmarks/results/model-experiments.md)
    kin_comparison: float = 0.0  # weight of J_kin and J_cmp (loss.MTCMLoss.loss_kin,
    # loss_cmp); > 0 adds kin.KinComparison, which compares each candidate with the others of
    # the described kind ("the rightmost tube", "the small bottle").  A position among like
    # objects was the worst-scoring case (ds1000x6, LAB, seed 0: 37.9 % of 269, below a guess
    # among them).  full, 5 epochs on ds1000, seeds 0-3 paired: positions among like objects
    # on ds1000x6's test split 69.0 % against 42.2 (p = 0.002), sizes 53.7 against 45.6, the
    # total +1.39 points, within seed noise (p = 0.32), positions alone of their kind -4.9
    # (benchmarks/results/model-experiments.md).  Off by default: not in the paper, and it learns only from templated frames
    kin_position_weight: float = 8.0  # J_cmp's weight on the candidates of a frame with a
    # position: one frame in ten has one, one in thirty among like objects, against one in five
    # with a size.  The measured runs used 8; 1 with the bilinear head is not measured
    input_dropout: float = 0.0  # dropout on o_t, o_c and o_l before the perception MLPs
    margin: float = 0.2  # triplet / hinge margin on cosine similarities
    branch_loss: str = "triplet"  # J_l/J_t/J_c form; see loss.MTCMLoss ("embedding", the hinge
    # embedding form, collapsed to the margin from epoch 3 in every measured run)
    negative_k: str = "instruction"  # J_p's second term, as in the paper: another object's
    # instruction against the target, f(g1(k), g2(i)); "candidate": instruction i against a
    # random candidate k, the form the first two protocols ran with
    weights: dict = field(default_factory=lambda: {"c": 1.0, "t": 1.0, "l": 1.0, "p": 1.0,
                                                   "src": 0.1})  # the paper's lambdas

    def __post_init__(self):
        if self.norm not in ("batch", "layer"):
            raise ValueError(f"norm must be batch or layer, got {self.norm!r}")
        if self.relation_language not in ("o_l", "l"):
            raise ValueError(f"relation_language must be o_l or l, got {self.relation_language!r}")
        if self.landmark_attention and not (self.relation_head or self.landmark_relation):
            raise ValueError("landmark_attention supervises a landmark query: it needs "
                             "relation_head (--relation-head) or landmark_relation "
                             "(--landmark-relation)")
        if self.negation_relation and not self.landmark_relation:
            raise ValueError("negation_relation teaches the landmark relation: it needs "
                             "landmark_relation (--landmark-relation)")
        if self.relation_head and self.landmark_relation:
            raise ValueError("relation_head and landmark_relation are two relation heads: "
                             "choose one")
        if min(self.landmark_relation, self.landmark_attention, self.kin_comparison,
               self.kin_position_weight, self.language_source) < 0:
            raise ValueError("landmark_relation, landmark_attention, kin_comparison, "
                             "kin_position_weight and language_source are loss weights: they "
                             "must be >= 0")
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {', '.join(VARIANTS)}, got {self.variant!r}")

    def to_dict(self) -> dict:
        return asdict(self)

    def with_(self, **kw) -> "ModelConfig":
        return replace(self, **kw)


def preset(name: str, **overrides) -> ModelConfig:
    """``cpu`` (the default, minutes here) or ``paper`` (the paper's dimensions)."""
    if name == "cpu":
        return ModelConfig(**overrides)
    if name == "paper":
        paper = dict(lstm_hidden=1024, lstm_layers=3, lab_channels=6, tab_hidden=2048,
                     ncab_channels=512, mlp_hidden=1024, mlp_layers=3, embed_dim=1024)
        return ModelConfig(**{**paper, **overrides})  # an override wins over the paper's width
    raise ValueError(f"preset must be cpu or paper, got {name!r}")


@dataclass(frozen=True)
class TrainConfig:
    epochs: int = 30
    batch_size: int = 32  # paper: 128 (PFN-PIC), 64 (WRS-PV); smaller suits small datasets
    lr: float = 1e-3  # paper: 2e-4 at batch 128 for 100 epochs, too slow for a CPU run's few
    # epochs (val top-1 after 4, full, seed 0: 0.597 at 2e-4, 0.643 at 1e-3, 0.613 at 3e-3)
    betas: tuple[float, float] = (0.9, 0.99)  # the paper prints (0.99, 0.9), which breaks
    # Adam's beta1 < sqrt(beta2) condition; measured: a 15-epoch run diverged at epoch 13 and the
    # source term stalled (J_src 1.2 after 4 epochs vs 0.29 with these).  --betas 0.99,0.9 restores
    seed: int = 0
    patience: int = 5  # early stopping on validation top-1
    delta_c: int = 50  # context growth in pixels (paper's best on PFN-PIC)
    weight_decay: float = 0.0  # Adam's L2 penalty; the paper gives none
    lr_schedule: str = "constant"  # the paper gives none; "cosine" anneals lr to 0 over the
    # run's steps (train.learning_rate).  full, seed 0, 10 epochs on ds1000: last-epoch val
    # 0.733 against 0.694 at a constant 1e-3, the best checkpoints equal on test (73.7 %)
    # Encoders (docs/model.md): the defaults ship in wheels; the network's input widths follow
    # whatever these produce (train.fit_dims), so bert-large or ResNet-50 need no other flag.
    text_encoder: str | None = None  # a local Hugging Face BERT folder; None = all-MiniLM-L6-v2
    backbone: str = "efficientnet-lite0"  # or "resnet50" (the paper's), with vision_weights
    vision_weights: str | None = None  # a torchvision ResNet-50 state dict file
    float64: bool = False  # double precision: only for exact 1- vs N-process comparisons
    # Fine-tune EfficientNet-Lite0 on the training datasets' object labels first (model.adapt,
    # AdaptConfig's defaults and this run's seed), into the run folder, and train on its
    # features.  Off here, so that a protocol run is the paper's frozen ImageNet encoder unless
    # asked; `mtcm train` turns it on (docs/model.md, "Training").
    adapt_vision: bool = False

    def __post_init__(self):
        # A run of no epochs, no batch or no patience would load every feature first and then
        # fail, or stop, far from the mistyped number.
        for name in ("epochs", "batch_size", "patience"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"lr_schedule must be one of {', '.join(LR_SCHEDULES)}, "
                             f"got {self.lr_schedule!r}")


@dataclass(frozen=True)
class AdaptConfig:
    """model.adapt: fine-tuning the vision encoder on a dataset's object labels."""
    epochs: int = 4  # ds1000, seed 0, val category by epoch 0.842, 0.870, 0.892, 0.888: flat by 4
    lr: float = 3e-4  # the pretrained blocks; a new head starts from nothing and takes head_lr
    head_lr: float = 1e-3
    batch_size: int = 64
    seed: int = 0
    flip: bool = True  # mirror half of each batch (on the block's map): objects lie any way round
    from_block: int | None = None  # the first block fine-tuned; None = the one after the
    # context block (11 of Lite0's 16), so nCAB's context map keeps ImageNet's meaning.  A
    # lower block adapts the context map too (model.adapt.Adapter)

    def __post_init__(self):
        if self.epochs < 1 or self.batch_size < 1:
            raise ValueError("epochs and batch_size must be at least 1")
        if self.lr <= 0 or self.head_lr <= 0:
            raise ValueError("lr and head_lr must be positive")
