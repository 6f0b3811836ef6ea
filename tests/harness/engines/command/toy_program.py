"""A tiny external program for the command engine's tests (plain Python + numpy, nothing from rtbench).

    python toy_program.py MODE OUT WIDTH HEIGHT

writes a W×H image whose pixel (x, y) is (x/W, y/H, 0.25) in the format of OUT's extension (pfm; png as 8-bit
sRGB; exr and hdr through OpenImageIO), after doing what MODE says: ``ok``, ``exit3`` (stderr, exit status 3),
``nooutput``, ``garbage`` (a file that is no image), ``wrongsize`` (one pixel too wide), ``sleep`` (30 s),
``nan`` (pixel (1, 0) is NaN), ``render_s`` (prints ``rtbench: render_s=0.125``), ``child-sleep`` (a child
process that would outlive a killed parent), ``meshes`` (reads the JSON scene, the 5th argument, and each
mesh's binary PLY beside it; prints ``mesh FILE: V vertices, T triangles, sum S`` on stderr; exit 4 when a
file is missing).
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np


def image(w: int, h: int) -> np.ndarray:
    x = np.arange(w)[None, :] / w
    y = np.arange(h)[:, None] / h
    return np.stack(np.broadcast_arrays(x, y, np.full((h, w), 0.25)), axis=-1).astype(np.float32)


def write(path: str, img: np.ndarray) -> None:
    if path.endswith(".pfm"):
        h, w, _ = img.shape
        with open(path, "wb") as f:
            f.write(f"PF\n{w} {h}\n-1\n".encode())
            f.write(np.ascontiguousarray(img[::-1], dtype="<f4").tobytes())
    elif path.endswith(".png"):
        import zlib

        enc = np.where(img <= 0.0031308, 12.92 * img, 1.055 * np.power(np.maximum(img, 0), 1 / 2.4) - 0.055)
        rgb = np.clip(np.round(enc * 255), 0, 255).astype(np.uint8)
        h, w, _ = rgb.shape
        raw = b"".join(b"\x00" + rgb[r].tobytes() for r in range(h))

        def chunk(kind: bytes, data: bytes) -> bytes:
            import struct

            return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

        import struct

        with open(path, "wb") as f:
            f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                    + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
    elif path.endswith((".exr", ".hdr")):  # through OpenImageIO, as a C++ tracer would write them
        import OpenImageIO as oiio

        h, w, _ = img.shape
        out = oiio.ImageOutput.create(path)
        out.open(path, oiio.ImageSpec(w, h, 3, "float" if path.endswith(".exr") else "uint8"))
        out.write_image(np.ascontiguousarray(img))
        out.close()
    else:
        raise SystemExit(f"toy_program: cannot write {path}")


def read_ply(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """A binary little-endian PLY of ``double x y z`` vertices and ``uchar count, int indices`` triangles."""
    end = data.index(b"end_header\n") + len(b"end_header\n")
    counts = {w[1]: int(w[2]) for w in (line.split() for line in data[:end].decode().splitlines())
              if w and w[0] == "element"}
    nv, nf = counts["vertex"], counts["face"]
    v = np.frombuffer(data, "<f8", nv * 3, end).reshape(nv, 3)
    faces = np.frombuffer(data, np.dtype([("n", "u1"), ("i", "<i4", 3)]), nf, end + nv * 24)
    assert (faces["n"] == 3).all()
    return v, faces["i"]


def main() -> int:
    mode, out, w, h = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    print(f"toy_program: mode {mode}", file=sys.stderr)
    if mode == "exit3":
        print("toy_program: cannot parse the scene (line 7)", file=sys.stderr)
        return 3
    if mode == "nooutput":
        return 0
    if mode == "sleep":
        time.sleep(30)
    if mode == "child-sleep":
        subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
        time.sleep(30)
    if mode == "meshes":
        import json
        from pathlib import Path

        scene_path = Path(sys.argv[5])
        for o in json.loads(scene_path.read_text())["object"]:
            if o["type"] != "mesh":
                continue
            ply = scene_path.parent / o["file"]
            if not ply.is_file():
                print(f"toy_program: no mesh file {ply}", file=sys.stderr)
                return 4
            v, t = read_ply(ply.read_bytes())
            print(f"mesh {o['file']}: {len(v)} vertices, {len(t)} triangles, sum {v.sum():.17g}", file=sys.stderr)
    if mode == "garbage":
        with open(out, "wb") as f:
            f.write(b"this is not an image")
        return 0
    img = image(w + (1 if mode == "wrongsize" else 0), h)
    if mode == "nan":
        img[0, 1, :] = np.nan
    if mode == "render_s":
        print("rtbench: render_s=0.125")
    write(out, img)
    return 0


if __name__ == "__main__":
    sys.exit(main())
