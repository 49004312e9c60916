"""Optional camera noise and blur, applied to the RGB image after rendering (docs/rendering.md).

The scene is built, settled, rendered and labelled first; then the image alone is blurred
(a Gaussian of standard deviation ``blur`` pixels) and given sensor noise (independent Gaussian
noise per pixel and channel, ``camera_noise`` 8-bit levels standard deviation, rounded and
clipped to 0..255).  The noise draws from its own generator, seeded from the scene's seed and a
fixed stream number, never from the scene's generator: turning either effect on changes no pose,
mask, box or record, only the pixels of ``images/``.  Masks are never blurred.
"""
from __future__ import annotations

import numpy as np

NOISE_STREAM = 0xC0FFEE  # the noise generator is default_rng([scene_seed, NOISE_STREAM])
MAX_NOISE = 64.0  # 8-bit levels; beyond this the image is mostly noise
MAX_BLUR = 20.0  # pixels


def noise_rng(scene_seed: int) -> np.random.Generator:
    return np.random.default_rng([scene_seed, NOISE_STREAM])


def apply(rgb: np.ndarray, scene_seed: int, noise: float = 0.0, blur: float = 0.0) -> np.ndarray:
    """The image as the camera would give it: blurred, then noisy.  Both 0: ``rgb`` itself."""
    if not noise and not blur:
        return rgb
    out = rgb
    if blur:
        from PIL import Image, ImageFilter
        out = np.asarray(Image.fromarray(out).filter(ImageFilter.GaussianBlur(float(blur))))
    if noise:
        grain = noise_rng(scene_seed).normal(0.0, float(noise), out.shape)
        out = np.clip(np.rint(out + grain), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(out)


def check_value(name: str, value, top: float, unit: str) -> float:
    """A setting's value as a float in [0, top], or a one-line message naming the setting."""
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise ValueError(f"{name} must be a number of {unit} from 0 to {top:g} (0 = off), "
                             f"got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= top:
        raise ValueError(f"{name} must be a number of {unit} from 0 to {top:g} (0 = off), "
                         f"got {value!r}")
    return float(value)
