"""Compiled kernel: the triangle count of an OBJ file before it is parsed.

Hand-written because the count has to come before any allocation in proportion to the file
(the point of counting): a numpy form needs byte masks and cumulative sums of the file's size
(~2 GB of temporaries for a 256 MiB file), a Python loop over the lines takes seconds; this
scan allocates nothing and reads each byte once.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def obj_triangles(buf):
    """Triangles of the OBJ text ``buf`` (uint8): per line starting (after blanks) with the
    keyword ``f``, its vertex references minus 2 (the fan a polygon is triangulated into).
    """
    n = buf.shape[0]
    total = 0
    i = 0
    while i < n:
        while i < n and (buf[i] == 32 or buf[i] == 9):          # leading blanks
            i += 1
        face = i + 1 < n and buf[i] == 102 and (buf[i + 1] == 32 or buf[i + 1] == 9)
        if face:
            i += 1
            tokens = 0
            blank = True
            while i < n and buf[i] != 10:
                b = buf[i]
                is_blank = b == 32 or b == 9 or b == 13
                if blank and not is_blank:
                    tokens += 1
                blank = is_blank
                i += 1
            if tokens > 2:
                total += tokens - 2
        else:
            while i < n and buf[i] != 10:
                i += 1
        i += 1
    return total
