"""no corrupt file wedges a map.

Before: a resume chunk ``<key>.work/c*.npz`` with one flipped byte or cut short made every
rerun of ``rcdpr map`` fail with ``zipfile.BadZipFile`` (only OSError / ValueError were
caught); an edit of the stored map's ``meta`` attribute was served (no checksum covered it).
Now both are discarded, logged and recomputed, and the result equals a fresh computation.
"""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from rcdpr.mapping.engine import compute_map
from rcdpr.mapping.key import map_key
from rcdpr.mapping.store import MapStore
from test_store import FIELDS, KEY, random_map, small  # noqa: F401 -- the fixture


def _damage(raw: bytes, how: str) -> bytes:
    b = bytearray(raw)
    if how == "flip":
        b[len(b) // 2] ^= 0xFF          # inside an array: the zip CRC-32 fails
    elif how == "flip_header":
        b[40] ^= 0xFF                   # inside the first member's header
    elif how == "truncate":
        b = b[: len(b) - 30]            # the central directory is cut
    elif how == "half":
        b = b[: len(b) // 2]
    return bytes(b)


@pytest.mark.parametrize("how", ["flip", "flip_header", "truncate", "half"])
def test_damaged_resume_chunk_is_discarded_and_recomputed(small, tmp_path, how, caplog):  # noqa: F811
    p, path = small
    st = MapStore(tmp_path)
    key = map_key(p, path)
    ref = compute_map(p, path)
    st.save_chunk(key, 0, 2, {f: getattr(ref, f)[0:2] for f in FIELDS})
    st.save_chunk(key, 2, 4, {f: getattr(ref, f)[2:4] for f in FIELDS})
    bad = st.work_dir(key) / "c2-4.npz"
    bad.write_bytes(_damage(bad.read_bytes(), how))
    with caplog.at_level(logging.WARNING, logger="rcdpr.mapping.store"):
        fm = compute_map(p, path, store=st, chunk_size=2, workers=1)
    assert fm.meta["chunks_resumed"] == 1          # c0-2 resumed, c2-4 recomputed
    for f in FIELDS:
        assert_array_equal(getattr(fm, f), getattr(ref, f), err_msg=f)
    assert "discarding unreadable chunk" in caplog.text
    assert compute_map(p, path, store=st).meta["cache_hit"]   # not wedged: stored now


def test_load_chunk_never_raises(tmp_path):
    st = MapStore(tmp_path)
    fm = random_map((4, 5))
    st.save_chunk(KEY, 0, 4, {f: getattr(fm, f) for f in FIELDS})
    good = (st.work_dir(KEY) / "c0-4.npz").read_bytes()
    rng = np.random.default_rng(0)
    for k in range(60):                               # random single-byte flips
        b = bytearray(good)
        b[int(rng.integers(len(b)))] ^= int(rng.integers(1, 256))
        (st.work_dir(KEY) / "c0-4.npz").write_bytes(bytes(b))
        got = st.load_chunk(KEY, 0, 4, 5)
        if got is not None:                           # a flip the format does not notice
            for f in FIELDS:                          # (zip header padding): data intact
                assert_array_equal(got[f], getattr(fm, f), err_msg=f)


def test_edited_meta_is_detected(tmp_path):
    import h5py

    st = MapStore(tmp_path)
    st.save(random_map(), KEY)
    f = st.file_for(KEY)
    with h5py.File(f, "a") as h:
        meta = json.loads(h.attrs["meta"])
        meta["case"] = "edited"
        h.attrs["meta"] = json.dumps(meta, sort_keys=True)
    assert st.load(KEY) is None and not f.exists()


def test_map_without_meta_checksum_is_recomputed(tmp_path):
    """A file of the previous layout (no ``crc32_meta``) is not trusted."""
    import h5py

    st = MapStore(tmp_path)
    st.save(random_map(), KEY)
    with h5py.File(st.file_for(KEY), "a") as h:
        del h.attrs["crc32_meta"]
    assert st.load(KEY) is None


def test_unedited_meta_round_trips(tmp_path):
    st = MapStore(tmp_path)
    st.save(random_map(), KEY)
    assert st.load(KEY).meta == {"case": "x"}
