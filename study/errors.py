"""Error categories in the style of the paper's Table IV, assigned by rule instead of by hand.

The paper labels each wrong prediction with its main cause.  Here the first rule that fits
decides, in this order, using the instruction's tags and the chosen object's attributes:

  ES   erroneous sentence   the instruction does not single out the target (``unique`` false)
  NE   negation             the instruction uses a negation ("not the red one")
  SE   source error         the instruction names a source and the choice lies in another one
  RES  relation to source   the instruction gives a position in the source, the choice is in
                            the right source but elsewhere
  REL  relation to landmark the instruction refers to a landmark object
  SU   sentence understanding  the choice differs in a colour, size or category that the
                            instruction states
  TR   target recognition   the choice looks like the target (same category or same colour)
  O    others
"""
from __future__ import annotations

import pandas as pd

CATEGORIES = {"ES": "Erroneous sentence", "NE": "Negation", "SE": "Source error",
              "RES": "Relation to source", "REL": "Relation to landmark",
              "SU": "Sentence understanding", "TR": "Target recognition", "O": "Others"}


def categorise(tags: tuple, unique, chosen: dict | None, target: dict) -> str:
    tags = set(tags)
    if unique is False:
        return "ES"
    if "negation" in tags:
        return "NE"
    if chosen is None:
        return "O"  # clicked on no object at all
    same_source = chosen["source_id"] == target["source_id"]
    if "source" in tags and not same_source:
        return "SE"
    if "position" in tags and same_source:
        return "RES"
    if "landmark" in tags:
        return "REL"
    if any(a in tags and chosen[a] != target[a] for a in ("color", "size")) \
            or chosen["category"] != target["category"]:
        return "SU"
    if chosen["color"] == target["color"] or chosen["category"] == target["category"]:
        return "TR"
    return "O"


def error_table(answers: pd.DataFrame, items: pd.DataFrame, scenes: dict[str, dict],
                choice: str) -> pd.DataFrame:
    """Count wrong answers per category.  ``answers`` has instruction_id, correct and the
    ``choice`` column (chosen object id); columns: id, description, errors, share."""
    meta = items.set_index("instruction_id")
    wrong = answers[~answers["correct"].astype(bool)]
    cats = []
    for iid, chosen_id in zip(wrong["instruction_id"], wrong[choice]):
        it = meta.loc[iid]
        objs = {o["object_id"]: o for o in scenes[it["scene_id"]]["objects"]}
        cats.append(categorise(it["tags"], it["unique"], objs.get(chosen_id),
                               objs[it["target_id"]]))
    counts = pd.Series(cats, dtype=object).value_counts()
    total = int(counts.sum())
    return pd.DataFrame([{"id": c, "description": d, "errors": int(counts.get(c, 0)),
                          "share": counts.get(c, 0) / total if total else float("nan")}
                         for c, d in CATEGORIES.items()])
