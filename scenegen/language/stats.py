"""Corpus statistics for ``scenegen inspect``: tags, length, vocabulary, n-gram variety."""
from __future__ import annotations

import re
from collections import Counter

TOKEN = re.compile(r"[a-z0-9'-]+")


def tokens(text: str) -> list[str]:
    return TOKEN.findall(text.lower())


def corpus_stats(instructions: list[dict]) -> dict:
    n = len(instructions)
    if n == 0:
        return {"instructions": 0}
    toks = [tokens(r["text"]) for r in instructions]
    words = [t for ts in toks for t in ts]
    bigrams = [b for ts in toks for b in zip(ts, ts[1:])]
    trigrams = [b for ts in toks for b in zip(ts, ts[1:], ts[2:])]
    tags = Counter(t for r in instructions for t in r["tags"])
    return {
        "instructions": n,
        "origins": dict(Counter(r["origin"] for r in instructions).most_common()),
        "mean_words": round(len(words) / n, 2),
        "vocabulary": len(set(words)),
        "distinct_1": round(len(set(words)) / max(1, len(words)), 4),
        "distinct_2": round(len(set(bigrams)) / max(1, len(bigrams)), 4),
        "distinct_3": round(len(set(trigrams)) / max(1, len(trigrams)), 4),
        "distinct_texts": round(len({r["text"] for r in instructions}) / n, 4),
        "unique_share": round(sum(1 for r in instructions if r.get("unique", True)) / n, 4),
        "tags": {t: round(c / n, 4) for t, c in tags.most_common()},
    }
