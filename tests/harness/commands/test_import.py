"""rtbench import nff: the TOML it writes is the same scene as the NFF (content hash, reference image bytes)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from harness.cli import main
from harness.scene import load_scene


def _star() -> str:
    """A concave 16-vertex star on a tilted plane far from the origin, printed with %g: its rounding (≤ 5e-6·100)
    exceeds the TOML bound 1e-6·extent, within the validator's PRINTED_PLANAR_TOL·M."""
    rows = []
    for i in range(16):
        r = 0.9 if i % 2 else 0.4
        x, y = r * math.cos(2 * math.pi * i / 16), r * math.sin(2 * math.pi * i / 16)
        rows.append(f"{x + 100.0:g} {y - 0.2:g} {-1.3 + 0.3 * x:g}\n")
    return "".join(rows)


#: Every NFF entity the scene model renders today, %g-printed like SPD's output; the star; a coloured light; a
#: default material.
NFF = ("# rtbench import test\nv\nfrom 100 0 3\nat 100 0 0\nup 0 1 0\nangle 45\nhither 0.01\nresolution 16 12\n"
       "b 0.1 0.1 0.2\nl 101 3 4\nl 98 2 3 1 0.6 0.3\n"
       "s 100.8 0.5 -0.5 0.3   # before any f: the default material\n"
       "f 0.9 0.4 0.2 0.8 0.2 20 0 1\ns 99.4 0.2 -0.2 0.5\n"
       "f 0.6 0.6 0.6 0.5 0.5 100000 0 0\np 4\n98 -1 -2\n102 -1 -2\n102 -1 1\n98 -1 1\n"
       f"f 0.2 0.9 0.3 0.7 0.1 8 0 1\np 16\n{_star()}")


def test_import_nff_same_hash_and_bit_identical_reference_image(tmp_path: Path, capsys):
    from reference_tracer import render

    src = tmp_path / "star.nff"
    src.write_text(NFF)
    out = tmp_path / "star.toml"
    assert main(["import", "nff", str(src), "-o", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    a, b = load_scene(src), load_scene(out)
    assert a.content_hash() == b.content_hash()
    assert a.to_dict() == b.to_dict()
    assert [o.type for o in b.objects] == ["sphere", "sphere", "polygon", "polygon"]  # polygons stay polygons
    img_a = render(a.to_dict(), threads=1).image
    img_b = render(b.to_dict(), threads=1).image
    assert img_a.shape == (12, 16, 3) and np.asarray(img_a).tobytes() == np.asarray(img_b).tobytes()
    assert float(np.asarray(img_a).max()) > 0.0


def test_import_refuses_to_overwrite_and_reports_bad_nff(tmp_path: Path, capsys):
    src = tmp_path / "x.nff"
    src.write_text(NFF)
    out = tmp_path / "x.toml"
    out.write_text("")
    assert main(["import", "nff", str(src), "-o", str(out)]) == 2
    assert "pass --force" in capsys.readouterr().err
    src.write_text(NFF.replace("p 4\n", "p 5\n"))
    assert main(["import", "nff", str(src), "-o", str(out), "--force"]) == 2
    err = capsys.readouterr().err
    assert f'{src}:16: "p 5": expected 5 vertices, found 4 before "f"' in err and "Traceback" not in err
