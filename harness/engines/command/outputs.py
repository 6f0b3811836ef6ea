"""Reading a command engine's output image: ``exr | pfm | hdr | png`` → linear float32 ``(H, W, 3)``, row 0 on top.

==========  =====================================================================================================
format      how it is read
==========  =====================================================================================================
``exr``     OpenImageIO (:func:`harness.images.read_image`), linear as stored (half or float channels)
``hdr``     OpenImageIO, Radiance RGBE, linear as stored (8-bit mantissa: ≈ 0.4 % relative steps)
``pfm``     :func:`read_pfm` here (Portable Float Map: ``PF`` colour / ``Pf`` grey, scale < 0 little-endian,
            rows stored **bottom to top**, as every PFM writer does); linear float32 as stored
``png``     OpenImageIO, 8- or 16-bit, taken as **sRGB-encoded** and decoded to linear with the IEC 61966-2-1
            curve (:func:`harness.images.srgb_decode`); values above 1 cannot be stored, so a PNG engine is gated
            at its own floor (``harness.engines.command.THRESHOLDS_PNG``)
==========  =====================================================================================================

Every failure is an :class:`OSError` naming the file and what was wrong (the adapter turns it into an
``error`` cell).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from harness.images import read_image, srgb_decode

FORMATS = ("exr", "pfm", "hdr", "png")
#: the file name rtbench gives ``{output}`` for each format
EXTENSIONS = {"exr": ".exr", "pfm": ".pfm", "hdr": ".hdr", "png": ".png"}


def read_pfm(path: str | Path) -> np.ndarray:
    """A Portable Float Map as float32 ``(H, W, 3)``, row 0 at the top (the file stores the bottom row first)."""
    data = Path(path).read_bytes()
    fields: list[bytes] = []
    pos = 0
    while len(fields) < 4:  # "PF" w h scale, separated by any whitespace; one whitespace byte ends the header
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        start = pos
        while pos < len(data) and not data[pos:pos + 1].isspace():
            pos += 1
        if start == pos:
            raise OSError(f"{path}: not a PFM file (truncated header)")
        fields.append(data[start:pos])
    pos += 1
    magic, w_s, h_s, scale_s = fields
    if magic not in (b"PF", b"Pf"):
        raise OSError(f"{path}: not a PFM file (magic {magic[:8]!r}, expected PF or Pf)")
    try:
        w, h, scale = int(w_s), int(h_s), float(scale_s)
    except ValueError:
        raise OSError(f"{path}: not a PFM file (header {b' '.join(fields)[:60]!r})") from None
    if w <= 0 or h <= 0 or scale == 0.0:
        raise OSError(f"{path}: bad PFM header: width {w}, height {h}, scale {scale}")
    channels = 3 if magic == b"PF" else 1
    need = w * h * channels * 4
    if len(data) - pos < need:
        raise OSError(f"{path}: PFM data truncated: {len(data) - pos} bytes for {w}×{h}×{channels} floats "
                      f"({need} bytes)")
    dtype = np.dtype("<f4") if scale < 0 else np.dtype(">f4")
    img = np.frombuffer(data, dtype=dtype, count=w * h * channels, offset=pos).reshape(h, w, channels)
    img = img[::-1].astype(np.float32)
    if channels == 1:
        img = np.repeat(img, 3, axis=2)
    return np.ascontiguousarray(img)


def read_output(path: str | Path, fmt: str) -> np.ndarray:
    """The engine's output file in format ``fmt`` (module table) as linear float32 ``(H, W, 3)``."""
    path = Path(path)
    if fmt == "pfm":
        return read_pfm(path)
    img = read_image(path)
    if fmt == "png":
        img = np.asarray(srgb_decode(np.clip(img, 0.0, 1.0)), dtype=np.float32)
    return np.ascontiguousarray(img, dtype=np.float32)
