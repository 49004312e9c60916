"""Procedural daily objects for world v2: cutlery, tools, stationery, fruit and small things.

One builder per category, from boxes, cylinders and spheres, in the style of
scenegen.catalogue's builders (see shapes.py for the conventions).  Each is one model: its
colour varies per instance (among its category's colours) but its geometry is its own.  The
main colour covers most of the object; a second colour that covers a large share (a knife's
steel, a phone's screen) is found from the parts by colours.part_colours.
"""
from __future__ import annotations

import math

from ..catalogue import ALONG_X
from .shapes import ALONG_Y, STEEL, WOOD, accent, ball, box, cyl, handled, x_cyl_yaw, yaw


# --------------------------------------------------------------------------- kitchen
def fork(cat, rng, length, colour, rgba):
    handle = length * 0.62
    w = length * 0.05
    x0 = -length / 2
    parts = [box((handle / 2, w * 0.55, 0.0025), rgba, (x0 + handle / 2, 0, 0)),
             box((length * 0.06, w, 0.0022), rgba, (x0 + handle + length * 0.06, 0, 0))]
    tine_len = length * 0.26
    for k in range(4):
        y = (k - 1.5) * w * 0.55
        parts.append(box((tine_len / 2, w * 0.12, 0.002), rgba,
                         (length / 2 - tine_len / 2, y, 0)))
    return "procedural:fork", parts


def spoon(cat, rng, length, colour, rgba):
    bowl_r = length * rng.uniform(0.13, 0.16)
    handle = length - 2 * bowl_r
    x0 = -length / 2
    return "procedural:spoon", [
        box((handle / 2, length * 0.03, 0.0025), rgba, (x0 + handle / 2, 0, 0)),
        cyl(bowl_r, 0.008, rgba, (length / 2 - bowl_r, 0, 0.001))]


def knife(cat, rng, length, colour, rgba):
    handle = length * 0.45
    x0 = -length / 2
    blade = length - handle
    return "procedural:knife", [
        box((handle / 2, length * 0.045, length * 0.03), rgba, (x0 + handle / 2, 0, 0)),
        box((blade / 2, length * 0.06, 0.0015), STEEL, (x0 + handle + blade / 2, 0, 0))]


def spatula(cat, rng, length, colour, rgba):
    return handled(length, rng, rgba, 0.32, length * 0.09, 0.003, rgba, "spatula", 0.035)


def toothbrush(cat, rng, length, colour, rgba):
    asset, parts = handled(length, rng, rgba, 0.18, length * 0.045, length * 0.02, rgba,
                           "toothbrush", 0.04)
    parts.append(box((length * 0.07, length * 0.04, length * 0.025), accent("white"),
                     (length * 0.4, 0, length * 0.04)))
    return asset, parts


def egg(cat, rng, length, colour, rgba):
    """Three overlapping spheres, fat end at -x."""
    return "procedural:egg", [ball(length * 0.375, rgba, (-length * 0.125, 0, 0)),
                              ball(length * 0.35, rgba, (length * 0.03, 0, 0)),
                              ball(length * 0.3, rgba, (length * 0.2, 0, 0))]


# --------------------------------------------------------------------------- fruit
def _round_fruit(name, stem=True, poles=False):
    def build(cat, rng, length, colour, rgba):
        r = length / 2 * (0.86 if poles else 1.0)
        parts = [ball(r, rgba)]
        if stem:
            parts.append(cyl(length * 0.04, length * 0.18, WOOD, (0, 0, r + length * 0.05)))
        if poles:  # a lemon's pointed ends
            parts += [ball(length * 0.09, rgba, (s * (r + length * 0.02), 0, 0)) for s in (-1, 1)]
        return f"procedural:{name}", parts
    return build


apple = _round_fruit("apple")
orange = _round_fruit("orange", stem=False)
lemon = _round_fruit("lemon", stem=False, poles=True)


def banana(cat, rng, length, colour, rgba):
    """Five cylinders along an arc; brown tips."""
    radius = length * 0.085
    arc = math.radians(rng.uniform(55, 75))
    rad = length / arc
    seg = length / 5
    parts = []
    for k in range(5):
        a = -arc / 2 + arc * (k + 0.5) / 5
        x, y = rad * math.sin(a), rad * (1 - math.cos(a)) - rad * (1 - math.cos(arc / 2)) / 2
        parts.append(cyl(radius * (0.75 if k in (0, 4) else 1.0), seg * 1.08, rgba,
                         (x, y, 0), x_cyl_yaw(math.degrees(a))))
    for k, s in ((0, -1), (4, 1)):
        a = -arc / 2 + arc * (k + (1 if s > 0 else 0)) / 5
        x, y = rad * math.sin(a), rad * (1 - math.cos(a)) - rad * (1 - math.cos(arc / 2)) / 2
        parts.append(ball(radius * 0.55, WOOD, (x, y, 0)))
    return "procedural:banana", parts


# --------------------------------------------------------------------------- stationery
def _stick(name, radius_ratio, tip_rgba, tip_share, end_rgba=None, end_share=0.0):
    """A round stick along x: body in the main colour, a tip at +x, maybe an end at -x."""

    def build(cat, rng, length, colour, rgba):
        r = length * radius_ratio * rng.uniform(0.9, 1.1)
        body = length * (1 - tip_share - end_share)
        x0 = -length / 2 + length * end_share
        parts = [cyl(r, body, rgba, (x0 + body / 2, 0, 0), ALONG_X),
                 cyl(r * 0.55, length * tip_share, tip_rgba,
                     (length / 2 - length * tip_share / 2, 0, 0), ALONG_X)]
        if end_rgba is not None:
            parts.append(cyl(r * 1.02, length * end_share, end_rgba,
                             (-length / 2 + length * end_share / 2, 0, 0), ALONG_X))
        return f"procedural:{name}", parts

    return build


pencil = _stick("pencil", 0.04, WOOD, 0.1, accent("pink"), 0.07)
pen = _stick("pen", 0.055, STEEL, 0.08, accent("black"), 0.06)
screwdriver = _stick("screwdriver", 0.09, STEEL, 0.42)
paintbrush = _stick("paintbrush", 0.035, accent("black"), 0.16, None)
lipstick = _stick("lipstick", 0.16, accent("red"), 0.15)


def battery(cat, rng, length, colour, rgba):
    r = length * 0.145
    return "procedural:battery", [
        cyl(r, length * 0.96, rgba, (-length * 0.02, 0, 0), ALONG_X),
        cyl(r * 0.35, length * 0.04, STEEL, (length * 0.48, 0, 0), ALONG_X)]


def ruler(cat, rng, length, colour, rgba):
    w = length * rng.uniform(0.09, 0.11)
    parts = [box((length / 2, w / 2, 0.0015), rgba)]
    for k in range(1, 10):  # a mark every tenth, in black
        parts.append(box((0.0006, w * 0.18, 0.0003), accent("black"),
                         (-length / 2 + length * k / 10, w * 0.3, 0.0017)))
    return "procedural:ruler", parts


def eraser(cat, rng, length, colour, rgba):
    half = (length / 2, length * 0.33, length * 0.16)
    sleeve = accent(str(rng.choice(["blue", "white", "black"])))
    return "procedural:eraser", [box(half, rgba),
                                 box((length * 0.2, half[1] * 1.04, half[2] * 1.08), sleeve,
                                     (length * 0.22, 0, 0))]


def sticky_notes(cat, rng, length, colour, rgba):
    return "procedural:sticky_notes", [box((length / 2, length / 2 * 0.98, length * 0.09), rgba)]


def stapler(cat, rng, length, colour, rgba):
    w, h = length * 0.2, length * 0.12
    return "procedural:stapler", [
        box((length / 2, w / 2, h * 0.3), accent("black"), (0, 0, -h * 0.35)),
        box((length * 0.46, w * 0.46, h * 0.45), rgba, (length * 0.02, 0, h * 0.35))]


def usb_stick(cat, rng, length, colour, rgba):
    body = length * 0.72
    return "procedural:usb_stick", [
        box((body / 2, length * 0.15, length * 0.06), rgba, (-length / 2 + body / 2, 0, 0)),
        box(((length - body) / 2, length * 0.11, length * 0.035), STEEL,
            (length / 2 - (length - body) / 2, 0, 0))]


# --------------------------------------------------------------------------- home
def scissors(cat, rng, length, colour, rgba):
    """Two steel blades crossing at a pivot, two ring handles (discs) in the main colour."""
    blade = length * 0.72
    ring = length * 0.16
    parts = []
    for s in (-1, 1):
        parts.append(box((blade / 2, length * 0.035, 0.002), STEEL,
                         (length / 2 - blade / 2, s * length * 0.03, 0), yaw(-s * 5)))
        parts.append(cyl(ring, 0.007, rgba, (-length / 2 + ring, s * ring * 1.05, 0)))
    return "procedural:scissors", parts


def phone(cat, rng, length, colour, rgba):
    half = (length / 2, length * 0.24, length * 0.045)
    return "procedural:phone", [box(half, rgba),
                                box((half[0] * 0.88, half[1] * 0.86, 0.0008), accent("black"),
                                    (0, 0, half[2] + 0.0008))]


def glasses_case(cat, rng, length, colour, rgba):
    """A stadium: a box between two half-round ends (cylinders standing up)."""
    w = length * rng.uniform(0.36, 0.42)
    h = w * 0.7
    core = length - w
    return "procedural:glasses_case", [
        box((core / 2, w / 2, h / 2), rgba),
        cyl(w / 2, h, rgba, (-core / 2, 0, 0)), cyl(w / 2, h, rgba, (core / 2, 0, 0))]


def comb(cat, rng, length, colour, rgba):
    spine_w = length * 0.07
    parts = [box((length / 2, spine_w / 2, 0.002), rgba, (0, length * 0.1, 0))]
    n = 14
    for k in range(n):
        x = -length / 2 + length * (k + 0.5) / n
        parts.append(box((length * 0.012, length * 0.07, 0.0018), rgba, (x, length * 0.03 - 0.02 * length, 0)))
    return "procedural:comb", parts


def die(cat, rng, length, colour, rgba):
    h = length / 2
    pip = accent("white" if colour in ("black", "red", "blue", "green") else "black")
    parts = [box((h, h, h), rgba)]
    for x, y in ((-0.5, -0.5), (0.5, 0.5), (0, 0), (-0.5, 0.5), (0.5, -0.5)):  # five on top
        parts.append(box((h * 0.1, h * 0.1, 0.0004), pip, (x * h, y * h, h + 0.0004)))
    return "procedural:die", parts


def candle(cat, rng, length, colour, rgba):
    r = length * rng.uniform(0.22, 0.32)
    return "procedural:candle", [cyl(r, length * 0.94, rgba, (0, 0, -length * 0.03)),
                                 cyl(r * 0.06, length * 0.06, accent("black"), (0, 0, length * 0.47))]


def soap(cat, rng, length, colour, rgba):
    w, h = length * 0.62, length * 0.28
    return "procedural:soap", [box(((length - w) / 2 + w * 0.01, w / 2, h / 2), rgba),
                               cyl(w / 2, h, rgba, (-(length - w) / 2, 0, 0)),
                               cyl(w / 2, h, rgba, ((length - w) / 2, 0, 0))]


def tape_roll(cat, rng, length, colour, rgba):
    w = length * rng.uniform(0.3, 0.5)
    return "procedural:tape_roll", [cyl(length / 2, w, rgba),
                                    cyl(length * 0.3, w * 1.02, WOOD)]


def wallet(cat, rng, length, colour, rgba):
    half = (length / 2, length * 0.38, length * 0.08)
    return "procedural:wallet", [box(half, rgba),
                                 box((half[0] * 0.4, half[1] * 1.01, half[2] * 0.5), rgba,
                                     (half[0] * 0.6, 0, half[2] * 0.6))]


def key(cat, rng, length, colour, rgba):
    head_r = length * 0.2
    shaft = length - 2 * head_r
    parts = [cyl(head_r, 0.003, rgba, (-length / 2 + head_r, 0, 0)),
             box((shaft / 2, length * 0.05, 0.0015), rgba, (length / 2 - shaft / 2, 0, 0))]
    for k in range(3):
        parts.append(box((length * 0.03, length * 0.04, 0.0015), rgba,
                         (length * (0.1 + 0.12 * k), -length * 0.08, 0)))
    return "procedural:key", parts


def lighter(cat, rng, length, colour, rgba):
    body = length * 0.8
    half_y, half_z = length * 0.16, length * 0.1
    return "procedural:lighter", [
        box((body / 2, half_y, half_z), rgba, (-length / 2 + body / 2, 0, 0)),
        box(((length - body) / 2, half_y * 0.9, half_z * 0.9), STEEL,
            (length / 2 - (length - body) / 2, 0, 0))]


def toy_car(cat, rng, length, colour, rgba):
    w, h = length * 0.42, length * 0.18
    wheel = length * 0.12
    parts = [box((length / 2, w / 2, h / 2), rgba, (0, 0, 0)),
             box((length * 0.25, w * 0.45, h * 0.45), rgba, (-length * 0.05, 0, h * 0.9))]
    for x in (-0.3, 0.3):
        for y in (-1, 1):
            parts.append(cyl(wheel, w * 0.12, accent("black"), (x * length, y * w / 2, -h / 2), ALONG_Y))
    return "procedural:toy_car", parts


def calculator(cat, rng, length, colour, rgba):
    half = (length / 2, length * 0.32, length * 0.05)
    parts = [box(half, rgba),
             box((half[0] * 0.25, half[1] * 0.8, 0.0006), accent("grey"),
                 (half[0] * 0.65, 0, half[2] + 0.0006))]
    for i in range(4):
        for j in range(3):
            parts.append(box((half[0] * 0.06, half[1] * 0.16, 0.001), accent("grey"),
                             (half[0] * (-0.75 + 0.33 * i), half[1] * 0.5 * (j - 1), half[2] + 0.001)))
    return "procedural:calculator", parts


def computer_mouse(cat, rng, length, colour, rgba):
    w = length * 0.58
    h = length * 0.3
    return "procedural:computer_mouse", [box((length * 0.3, w / 2, h / 2), rgba, (-length * 0.2, 0, 0)),
                                         cyl(w / 2, h, rgba, (length / 2 - w / 2, 0, 0)),
                                         ball(h * 0.35, rgba, (-length / 2 + h * 0.35, 0, 0))]


def clothes_peg(cat, rng, length, colour, rgba):
    w = length * 0.14
    return "procedural:clothes_peg", [
        box((length / 2, w / 2, length * 0.06), rgba, (0, 0, length * 0.065)),
        box((length / 2, w / 2, length * 0.06), rgba, (0, 0, -length * 0.065)),
        cyl(length * 0.07, w * 1.1, STEEL, (0, 0, 0), ALONG_Y)]


# Builder name (as categories.toml names it) -> builder.
BUILDERS = {
    "fork": fork, "spoon": spoon, "knife": knife, "spatula": spatula, "toothbrush": toothbrush,
    "egg": egg, "apple": apple, "orange": orange, "lemon": lemon, "banana": banana,
    "pencil": pencil, "pen": pen, "screwdriver": screwdriver, "paintbrush": paintbrush,
    "lipstick": lipstick, "battery": battery, "ruler": ruler, "eraser": eraser,
    "sticky_notes": sticky_notes, "stapler": stapler, "usb_stick": usb_stick,
    "scissors": scissors, "phone": phone, "glasses_case": glasses_case, "comb": comb, "die": die,
    "candle": candle, "soap": soap, "tape_roll": tape_roll, "wallet": wallet, "key": key,
    "lighter": lighter, "toy_car": toy_car, "calculator": calculator,
    "computer_mouse": computer_mouse, "clothes_peg": clothes_peg,
}
