"""Pictures of what the model looked at: the nCAB attention over each candidate's context, the
chosen (magenta) and true (green) boxes, the candidate a relation head's landmark query weighs
most (orange, where the model has one and the instruction may name a landmark: a templated
one's tags say whether it does, a person's carry none), the candidates the kin comparison takes
to be of the described kind (cyan, membership above one half, where the model has one), and a
saliency over the instruction's sub-word tokens.

Token saliency: LAB's own attention acts on the Bi-LSTM's hidden state, not on tokens, so the
per-token picture is gradient x input of the chosen candidate's score with respect to each
token embedding, normalised to [0, 1].
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from PIL import Image, ImageDraw, ImageFont

from scenegen.dataset import Dataset

from .data import collate, scored_split
from .features import context_box
from .train import encoder_kw, load_checkpoint, load_sets

HEAT = np.array([255, 40, 40], dtype=np.float32)
KIN = (0, 190, 255)


def _font(size):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:
        return ImageFont.load_default()


def explain(checkpoint, root, out: str | Path, split: str | None = "test", n: int = 8,
            progress: bool = False) -> list[Path]:
    model, cfg, tcfg, _ = load_checkpoint(checkpoint)
    sets = load_sets([root], tcfg.delta_c, progress, **encoder_kw(tcfg))
    samples = scored_split(sets, split)[:n]
    from .encoders import TextEncoder
    tok = TextEncoder(tcfg.text_encoder).tokenizer
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for s in samples:
        batch = collate([s], sets)
        tokens = batch["tokens"].clone().requires_grad_(True)
        res = model(tokens, batch["lengths"], batch["f_t"], batch["f_c"], batch["x_r"],
                    batch["owner"])
        top = int(torch.argmax(res["score"]))
        res["score"][top].backward()
        sal = (tokens.grad * tokens).sum(-1).abs()[0].detach().numpy()  # (T,)
        sal = sal / (sal.max() + 1e-12)
        words = tok.convert_ids_to_tokens(tok(s.instruction["text"], truncation=True,
                                              max_length=40)["input_ids"])
        look = None
        if "landmark_logp" in res and _may_name_landmark(s.instruction):
            p = res["landmark_logp"].detach().exp()
            look = (int(torch.argmax(p)), float(p.max()))
        kin = None
        if "kin_logit" in res:  # which candidates are of the kind, and does the chosen hold
            kin = ((res["kin_logit"].detach() > 0).nonzero().flatten().tolist(),
                   float(torch.sigmoid(res["compare_logit"].detach()[top])))
        paths.append(_draw(Dataset(root), s, res["a_c"].detach().numpy(), top, tcfg.delta_c,
                           words, sal, out, look, kin))
    return paths


def _may_name_landmark(instruction: dict) -> bool:
    """The query always points somewhere; without a landmark in the words its pick means
    nothing, and an orange box there reads as a reason.  Only the generator's tags are
    complete; human-written and imported instructions carry none, so their query is drawn."""
    return instruction.get("origin") != "template" or "landmark" in instruction["tags"]


def _draw(ds, s, a_c, top, delta_c, words, sal, out: Path, look=None, kin=None) -> Path:
    scene = s.scene
    with Image.open(ds.image_path(scene)) as im:
        img = im.convert("RGB")
    base = np.asarray(img, dtype=np.float32)
    heat = np.zeros(base.shape[:2], dtype=np.float32)
    for i, o in enumerate(scene["objects"]):
        x0, y0, x1, y1 = context_box(o["bbox"], delta_c, scene["width"], scene["height"])
        up = np.asarray(Image.fromarray((a_c[i] * 255).astype(np.uint8)).resize(
            (x1 - x0, y1 - y0), Image.BILINEAR), dtype=np.float32) / 255
        heat[y0:y1, x0:x1] = np.maximum(heat[y0:y1, x0:x1], up)
    mixed = base * (1 - 0.55 * heat[..., None]) + HEAT * 0.55 * heat[..., None]
    k = max(1, 480 // img.width)  # small renders are scaled up so the words fit under them
    pic = Image.fromarray(mixed.clip(0, 255).astype(np.uint8)).resize(
        (img.width * k, img.height * k), Image.NEAREST)
    font = _font(12)
    probe = ImageDraw.Draw(pic)
    lines, x = 1, 4
    for word in words:
        width = probe.textlength(word, font=font) + 6
        if x + width > pic.width:
            lines, x = lines + 1, 4
        x += width
    canvas = Image.new("RGB", (pic.width, pic.height + 20 * lines + 30 + 20 * bool(kin)),
                       "white")
    canvas.paste(pic, (0, 0))
    d = ImageDraw.Draw(canvas)
    # The landmark query's box sits 3 px outside the others, the kind's 6 px: often the
    # target is the landmark's pick and of its own kind.
    marks = [(s.target, (0, 200, 0), 0), (top, (255, 0, 220), 0)]
    marks += [(look[0], (255, 150, 0), 3)] if look else []
    marks += [(i, KIN, 6) for i in kin[0]] if kin else []
    for idx, colour, out_by in marks:
        x, y, w, h = (v * k for v in scene["objects"][idx]["bbox"])
        d.rectangle([x - out_by, y - out_by, x + w - 1 + out_by, y + h - 1 + out_by],
                    outline=colour, width=2)
    x, y = 4, pic.height + 6
    for word, v in zip(words, list(sal) + [0.0] * (len(words) - len(sal))):
        width = d.textlength(word, font=font) + 6
        if x + width > canvas.width:
            x, y = 4, y + 20
        shade = int(255 - 200 * v)
        d.rectangle([x - 2, y - 2, x + width - 4, y + 15], fill=(255, shade, shade))
        d.text((x, y), word, fill=(0, 0, 0), font=font)
        x += width
    verdict = "correct" if top == s.target else "wrong"
    d.text((4, y + 24), f"{verdict}: chose {scene['objects'][top]['object_id']} (magenta), "
           f"target {scene['objects'][s.target]['object_id']} (green)"
           + (f", landmark query on {scene['objects'][look[0]]['object_id']} (orange, "
              f"p = {look[1]:.2f})" if look else ""), fill=(0, 0, 0), font=font)
    if kin:
        d.text((4, y + 44), f"{len(kin[0])} of the described kind (cyan); the chosen holds the "
               f"comparison among them with p = {kin[1]:.2f}", fill=(0, 0, 0), font=font)
    path = out / f"{s.instruction['instruction_id']}.png"
    canvas.save(path)
    return path
