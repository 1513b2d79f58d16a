"""The label store's file fingerprint, exactly (``trav.io.file_fingerprint``).

Stored labels are kept under their frame's fingerprint: a change of the formula (its separator,
its length) would make every label a user has computed look stale and relabel whole drives.
The expected value is worked out here from ``os.stat`` with hashlib, not by the code under test.
"""

from __future__ import annotations

import hashlib
import os

from trav.io import file_fingerprint


def test_fingerprint_is_the_sha1_of_the_stat_lines_cut_to_16_hex(tmp_path):
    a, b, missing = tmp_path / "a.png", tmp_path / "b.bin", tmp_path / "gone.txt"
    a.write_bytes(b"image")
    b.write_bytes(b"scan" * 10)
    lines = []
    for p in (a, b):
        st = os.stat(p)
        lines.append(f"{p}|{st.st_size}|{st.st_mtime_ns}|{st.st_ctime_ns}|{st.st_ino}")
    lines.append(f"{missing}|-1|-1|-1|-1")
    want = hashlib.sha1("\n".join(lines).encode()).hexdigest()[:16]
    got = file_fingerprint([a, b, missing])
    assert got == want
    assert len(got) == 16 and int(got, 16) >= 0


def test_fingerprint_of_one_file_and_of_none(tmp_path):
    a = tmp_path / "a.png"
    a.write_bytes(b"x")
    st = os.stat(a)
    line = f"{a}|{st.st_size}|{st.st_mtime_ns}|{st.st_ctime_ns}|{st.st_ino}"
    assert file_fingerprint([a]) == hashlib.sha1(line.encode()).hexdigest()[:16]
    assert file_fingerprint([]) == hashlib.sha1(b"").hexdigest()[:16]
