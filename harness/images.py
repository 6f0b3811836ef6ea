"""Image I/O and encoding.

Convention: images in memory are ``(H, W, 3)`` **linear** RGB (Rec.709/sRGB primaries), row 0 at the top.
On disk: linear float32 OpenEXR (OpenImageIO) for data, 8-bit sRGB-encoded PNG (IEC 61966-2-1 transfer curve,
values clipped to [0, 1], encoded by OpenImageIO's colour conversion) for viewing.
Writes are atomic: a temporary file in the same directory, then rename.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np


def _colorconvert(pixels: np.ndarray, src: str, dst: str) -> np.ndarray:
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(np.ascontiguousarray(pixels, dtype=np.float32))
    out = oiio.ImageBufAlgo.colorconvert(buf, src, dst)
    if out.has_error:
        raise ValueError(f"OpenImageIO colour conversion {src} → {dst} failed: {out.geterror()}")
    return np.asarray(out.get_pixels(oiio.FLOAT), dtype=np.float32).reshape(pixels.shape)


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Linear → sRGB-encoded values in [0, 1]: the IEC 61966-2-1 curve (OpenImageIO's built-in colour config),
    input clipped to [0, 1]. (OpenImageIO rather than colour-science here: importing colour costs seconds and
    every ``rtbench render`` writes a PNG; the two agree to 5e-6.)"""
    return np.clip(_colorconvert(np.clip(linear, 0.0, 1.0), "linear", "sRGB"), 0.0, 1.0)


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """sRGB-encoded values in [0, 1] → linear (the inverse IEC 61966-2-1 curve)."""
    return np.clip(_colorconvert(np.clip(encoded, 0.0, 1.0), "sRGB", "linear"), 0.0, 1.0)


def to_srgb8(linear: np.ndarray) -> np.ndarray:
    """Linear RGB → 8-bit sRGB, rounded to nearest; a NaN shows as 0 (black), +inf as 255 (see metrics)."""
    return np.round(np.nan_to_num(srgb_encode(linear), nan=0.0) * 255.0).astype(np.uint8)


def box_downsample(image: np.ndarray, n: int) -> np.ndarray:
    """Average non-overlapping n×n blocks: an (nH, nW, C) image → (H, W, C) (the box filter of ``samples = n``)."""
    if n == 1:
        return image
    h, w = image.shape[0] // n, image.shape[1] // n
    return image[: h * n, : w * n].reshape(h, n, w, n, -1).mean(axis=(1, 3), dtype=np.float64).astype(image.dtype)


def _atomic_target(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    return Path(tmp)


def _write_oiio(path: Path, pixels: np.ndarray, fmt: str) -> None:
    import OpenImageIO as oiio

    path = Path(path)
    tmp = _atomic_target(path)
    try:
        out = oiio.ImageOutput.create(str(path))  # plugin chosen from the real extension
        if out is None:
            raise OSError(f"OpenImageIO cannot write {path}: {oiio.geterror()}")
        h, w, c = pixels.shape
        spec = oiio.ImageSpec(w, h, c, fmt)
        if fmt == "float":
            spec.attribute("compression", "zip")
        if not out.open(str(tmp), spec):
            raise OSError(f"OpenImageIO cannot open {tmp}: {out.geterror()}")
        ok = out.write_image(np.ascontiguousarray(pixels))
        out.close()
        if not ok:
            raise OSError(f"OpenImageIO failed writing {path}: {out.geterror()}")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_exr(path: str | Path, image: np.ndarray) -> None:
    """Write a linear float32 RGB OpenEXR (zip compression), atomically."""
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) image, got shape {img.shape}")
    _write_oiio(Path(path), img, "float")


def write_png(path: str | Path, image_linear: np.ndarray) -> None:
    """Write the sRGB-encoded 8-bit PNG of a linear RGB image, atomically."""
    _write_oiio(Path(path), to_srgb8(np.asarray(image_linear, dtype=np.float32)), "uint8")


def write_png8(path: str | Path, rgb8: np.ndarray) -> None:
    """Write an already display-encoded 8-bit RGB array (error maps), atomically."""
    _write_oiio(Path(path), np.asarray(rgb8, dtype=np.uint8), "uint8")


def read_image(path: str | Path) -> np.ndarray:
    """Read an image as float32 (H, W, 3). EXR/HDR are linear as stored; 8-bit PNG is returned as stored
    (display-encoded, scaled to [0, 1]) — call :func:`srgb_decode` for linear values."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise OSError(f"cannot read image {path}: {oiio.geterror()}")
    try:
        pixels = inp.read_image(format="float")
    finally:
        inp.close()
    if pixels is None:
        raise OSError(f"cannot read image {path}")
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    if pixels.shape[2] == 1:
        pixels = np.repeat(pixels, 3, axis=2)
    return np.ascontiguousarray(pixels[:, :, :3])


def write_render(exr_path: str | Path, image: np.ndarray) -> tuple[Path, Path]:
    """Write ``OUT.exr`` (linear float32) and ``OUT.png`` (sRGB) beside it; returns both paths."""
    exr = Path(exr_path)
    png = exr.with_suffix(".png")
    write_exr(exr, image)
    write_png(png, image)
    return exr, png
