"""The text encoder in bfloat16 (the Predictor's "auto" where the CPU has it natively): real
MiniLM, token embeddings beside the float32 ones that features are made with."""
from __future__ import annotations

import pytest
import torch

from model.encoders import TextEncoder

TEXTS = ["the mug", "bring me the long grey ruler thing from the bottom left box, not the one "
         "leaning against the big red book", "pick up the yellow tube-shaped thing"]


@pytest.fixture(scope="module")
def encoders():
    return TextEncoder(), TextEncoder(precision="bfloat16")


def test_bfloat16_runs_in_bfloat16_and_keeps_the_embeddings(encoders):
    f32, bf16 = encoders
    assert next(f32.model.parameters()).dtype == torch.float32
    assert next(bf16.model.parameters()).dtype == torch.bfloat16
    # One at a time (the Predictor's call) and as a padded batch (feature extraction's).
    for batch in ([[t] for t in TEXTS] + [TEXTS]):
        for a, b in zip(f32.encode(batch), bf16.encode(batch)):
            assert a.shape == b.shape and b.dtype == a.dtype
            cos = torch.nn.functional.cosine_similarity(torch.from_numpy(a).float(),
                                                        torch.from_numpy(b).float(), dim=-1)
            assert cos.min() > 0.999, cos


def test_an_unknown_precision_is_named():
    with pytest.raises(ValueError, match="text precision 'float16': choose one of float32, "
                                         "bfloat16"):
        TextEncoder(precision="float16")

