"""The text encoder's share of a warm prediction, and what cheaper forms of it would change.

    python benchmarks/text_encoder_latency.py

Times one instruction through the offline MiniLM-L6 (the prediction path's text encoder) on one
thread (what ``Predictor`` uses) and on two, and through an int8 copy of it
(``torch.ao.quantization.quantize_dynamic`` on its Linear layers), with how far the int8 copy's
token embeddings move from the float32 ones that every checkpoint was trained on.
"""
from __future__ import annotations

import copy
import statistics
import sys
import time
import warnings

import torch

from model.encoders import TextEncoder

TEXT = "pick up the grey salad dressing bottle next to the red ramekin in the top left box"


def median_ms(model, enc, threads: int, n: int = 40) -> tuple[float, torch.Tensor]:
    torch.set_num_threads(threads)
    times = []
    with torch.inference_mode():
        for _ in range(5 + n):  # 5 warm-up calls, then n timed ones
            t = time.perf_counter()
            out = model(**enc).last_hidden_state  # (1, T, 384)
            times.append(time.perf_counter() - t)
    return 1000 * statistics.median(times[5:]), out


def main() -> int:
    te = TextEncoder()
    enc = te.tokenizer([TEXT], return_tensors="pt")
    with warnings.catch_warnings():  # its deprecation notice: torchao is not installed here
        warnings.simplefilter("ignore")
        int8 = torch.ao.quantization.quantize_dynamic(copy.deepcopy(te.model), {torch.nn.Linear},
                                                      dtype=torch.qint8)
    base, ref = median_ms(te.model, enc, 1)
    two, _ = median_ms(te.model, enc, 2)
    q, out = median_ms(int8, enc, 1)
    cos = torch.nn.functional.cosine_similarity(ref, out, dim=-1)[0]  # (T,)
    print(f"MiniLM-L6, one instruction of {enc['input_ids'].shape[1]} tokens, median of 40 calls")
    print(f"  float32, 1 thread (Predictor's)   {base:6.2f} ms   baseline")
    print(f"  float32, 2 threads                {two:6.2f} ms   {two / base:.2f} x")
    print(f"  int8 dynamic, 1 thread            {q:6.2f} ms   {q / base:.2f} x; token embeddings' "
          f"cosine to float32: mean {cos.mean():.3f}, min {cos.min():.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
