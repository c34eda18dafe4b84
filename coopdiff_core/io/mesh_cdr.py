"""The layout of a serialised shape_msgs/Mesh (little-endian CDR), read without decoding it.

Standard library only: the node's mesh receiver (coopdiff_ros.mesh_gate) runs in a small child process
that refuses a huge mesh from these counts and should start in a fraction of a second.
"""

from __future__ import annotations

import struct


def mesh_layout(raw: bytes) -> tuple[int, int, int, int]:
    """(triangles, vertices, offset of the triangles, offset of the vertices) of a serialised Mesh.

    After the 4-byte encapsulation header (offsets aligned from there): uint32 triangle count,
    count x uint32[3]; uint32 vertex count (4-aligned), count x 3 float64 (8-aligned)."""
    if len(raw) < 8 or raw[:2] != b"\x00\x01":
        raise ValueError("Mesh: not a little-endian CDR message")
    body = 4  # CDR alignment counts from the end of the encapsulation header

    def aligned(pos: int, to: int) -> int:
        return body + -(-(pos - body) // to) * to

    (n_tri,) = struct.unpack_from("<I", raw, body)
    tri_at = body + 4
    count_at = aligned(tri_at + 12 * n_tri, 4)
    if count_at + 4 > len(raw):
        raise ValueError(f"Mesh: truncated ({len(raw)} bytes for {n_tri} triangles)")
    (n_vert,) = struct.unpack_from("<I", raw, count_at)
    vert_at = aligned(count_at + 4, 8) if n_vert else count_at + 4
    if vert_at + 24 * n_vert > len(raw):
        raise ValueError(f"Mesh: truncated ({len(raw)} bytes for {n_tri} triangles and {n_vert} vertices)")
    return n_tri, n_vert, tri_at, vert_at


def mesh_counts(raw: bytes) -> tuple[int, int]:
    """(triangles, vertices) of a serialised Mesh: its size can be refused before it is decoded."""
    return mesh_layout(raw)[:2]
