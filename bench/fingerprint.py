"""What the label store's per-frame fingerprint costs on a 1,000-frame drive (issue 23, item 6).

    python bench/fingerprint.py [--frames 1000] [--image-kb 600] [--scan-kb 2048]

Writes a folder-format drive of ``--frames`` frames (random bytes of the given sizes for the
image and the scan, plus the shared calib.yaml, frames.txt, poses.txt) to a temporary folder
and times, over every frame: trav's fingerprint (:func:`trav.io.file_fingerprint`: one ``stat``
per file: size, mtime, ctime, inode) against a content hash (SHA-1 of every byte of the same
files, what catching a same-size, same-mtime replacement by content would take). The content
hash is timed with the files in the page cache (the best case: just written); from a cold
disk it is bounded by the disk's read speed instead. Prints a table.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import tempfile
import time
from pathlib import Path

from trav.io import file_fingerprint


def write_drive(root: Path, frames: int, image_kb: int, scan_kb: int) -> list[list[Path]]:
    seq = root / "s0"
    for sub in ("images", "lidar"):
        (seq / sub).mkdir(parents=True, exist_ok=True)
    shared = [seq / "calib.yaml", seq / "frames.txt", seq / "poses.txt"]
    for p in shared:
        p.write_bytes(os.urandom(2048))
    out = []
    for i in range(frames):
        img, scan = seq / "images" / f"{i:06d}.png", seq / "lidar" / f"{i:06d}.bin"
        img.write_bytes(os.urandom(image_kb * 1024))
        scan.write_bytes(os.urandom(scan_kb * 1024))
        out.append([*shared, img, scan])
    return out


def content_hash(paths: list[Path]) -> str:
    h = hashlib.sha1()
    for p in paths:
        with open(p, "rb") as f:
            while chunk := f.read(1 << 20):
                h.update(chunk)
    return h.hexdigest()[:16]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--image-kb", type=int, default=600)
    ap.add_argument("--scan-kb", type=int, default=2048, help="an Ouster 64x2048 scan of 4 float32 is 2 MiB")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        inputs = write_drive(Path(d), a.frames, a.image_kb, a.scan_kb)
        total = sum(p.stat().st_size for fr in inputs for p in fr[3:]) + sum(p.stat().st_size for p in inputs[0][:3])
        rows = []
        for name, fn in (("stat: size, mtime, ctime, inode (trav)", file_fingerprint),
                         ("content: SHA-1 of every byte (page cache)", content_hash)):
            t = time.perf_counter()
            for fr in inputs:
                fn(fr)
            rows.append((name, time.perf_counter() - t))
    print(f"{a.frames} frames, {total / 2**30:.2f} GiB of frame files\n")
    print("| fingerprint | whole drive (s) | per frame (ms) |")
    print("|---|---:|---:|")
    for name, s in rows:
        print(f"| {name} | {s:.3f} | {1e3 * s / a.frames:.3f} |")


if __name__ == "__main__":
    main()
