"""Make fixtures/spd-masks.npz: SPD's own pictures (docs/*.png of the SPD repository) as 64 × 64 foreground
masks, for the orientation test. Run: ``python tests/harness/spd/make_masks.py DIR_WITH_SPD_PNGS``.

Foreground, per picture: the sky-blue background (0.078, 0.361, 0.753) is what it is not (gears, mount,
teapot, tetra, tree: farther than 60/255 from it in RGB); balls has no background (the floor fills it): the
spheres are its silver/blue pixels (blue ≥ green), the floor yellow; rings has none either (the white wall):
the rings are its saturated pixels (max − min channel > 64/255).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from PIL import Image

SIZE = 64
SKY = np.array([0.078, 0.361, 0.753]) * 255


def mask(name: str, png: Path) -> np.ndarray:
    rgb = np.asarray(Image.open(png).convert("RGB").resize((SIZE, SIZE), Image.BOX), dtype=np.float64)
    if name == "balls":
        return rgb[:, :, 2] >= rgb[:, :, 1]
    if name == "rings":
        return rgb.max(axis=2) - rgb.min(axis=2) > 64
    return np.linalg.norm(rgb - SKY, axis=2) > 60


def main(folder: str) -> None:
    names = ["balls", "gears", "mount", "rings", "teapot", "tetra", "tree"]
    out = Path(__file__).parent / "fixtures" / "spd-masks.npz"
    np.savez_compressed(out, **{n: np.packbits(mask(n, Path(folder) / f"{n}.png")) for n in names})
    print(out)


if __name__ == "__main__":
    main(sys.argv[1])
