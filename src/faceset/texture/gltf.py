"""A textured mesh as a glTF 2.0 binary (``.glb``): one buffer with positions, normals,
texture coordinates and indices, one PNG texture as the base colour, unlit-friendly PBR
material (metallic 0, roughness 1).

glTF keeps one texture coordinate per vertex, so a vertex used with several UVs (a seam) is
split: each distinct (vertex, corner UV) pair becomes one glTF vertex. glTF is metres, +y up,
+z toward the viewer; faceset's centimetres are scaled by 0.01. glTF's v runs downward, so
v_gltf = 1 - v.
"""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path

import numpy as np

from ..atomic import write_bytes
from ..geometry.normals import vertex_normals
from ..image.io import encode_image


def _pad(data: bytes, fill: bytes = b"\x00") -> bytes:
    return data + fill * (-len(data) % 4)


def corner_vertices(triangles: np.ndarray, corner_uv: np.ndarray):
    """The distinct (vertex, corner UV rounded to 6 decimals) pairs of a mesh's corners, as
    rows (vertex, u, v) in lexicographic order, and the row of each corner (T * 3,): what
    ``np.unique(rows, axis=0, return_inverse=True)`` gives, by one lexsort of the three
    columns (``unique`` with an axis sorts the rows as opaque records, several times slower)."""
    vertex = triangles.reshape(-1).astype(np.float64)
    uv = np.round(corner_uv.reshape(-1, 2), 6)
    order = np.lexsort((uv[:, 1], uv[:, 0], vertex))
    keys = np.column_stack([vertex, uv])[order]
    first = np.ones(len(keys), bool)
    first[1:] = np.any(keys[1:] != keys[:-1], axis=1)
    inverse = np.empty(len(keys), np.int64)
    inverse[order] = np.cumsum(first) - 1
    return keys[first], inverse


def write_glb(
    path: str | os.PathLike,
    vertices: np.ndarray,
    triangles: np.ndarray,
    corner_uv: np.ndarray,
    texture: np.ndarray | bytes,
) -> Path:
    """Write a mesh with per-corner UVs (T, 3, 2) and an RGB float texture (or its PNG
    bytes, where they are already encoded) as a .glb."""
    normals = vertex_normals(vertices, triangles)
    unique, inverse = corner_vertices(triangles, corner_uv)
    source = unique[:, 0].astype(np.int64)
    positions = (vertices[source] * 0.01).astype(np.float32)
    normal = normals[source].astype(np.float32)
    uv = np.stack([unique[:, 1], 1.0 - unique[:, 2]], axis=1).astype(np.float32)
    indices = inverse.reshape(-1).astype(np.uint32)
    png = texture if isinstance(texture, bytes) else encode_image(texture, ".png")
    chunks, views, offset = [], [], 0
    array, element = 34962, 34963  # glTF buffer-view targets
    blobs = (
        (positions.tobytes(), array),
        (normal.tobytes(), array),
        (uv.tobytes(), array),
        (indices.tobytes(), element),
        (png, None),
    )
    for blob, target in blobs:
        view = {"buffer": 0, "byteOffset": offset, "byteLength": len(blob)}
        if target:
            view["target"] = target
        views.append(view)
        chunks.append(_pad(blob))
        offset += len(chunks[-1])
    n = len(positions)
    gltf = {
        "asset": {"version": "2.0", "generator": "faceset"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [
            {
                "primitives": [
                    {
                        "attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2},
                        "indices": 3,
                        "material": 0,
                    }
                ]
            }
        ],
        "materials": [
            {
                "pbrMetallicRoughness": {
                    "baseColorTexture": {"index": 0},
                    "metallicFactor": 0.0,
                    "roughnessFactor": 1.0,
                }
            }
        ],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"magFilter": 9729, "minFilter": 9729}],
        "images": [{"bufferView": 4, "mimeType": "image/png"}],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": 5126,
                "count": n,
                "type": "VEC3",
                "min": positions.min(axis=0).tolist(),
                "max": positions.max(axis=0).tolist(),
            },
            {"bufferView": 1, "componentType": 5126, "count": n, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": n, "type": "VEC2"},
            {"bufferView": 3, "componentType": 5125, "count": len(indices), "type": "SCALAR"},
        ],
        "bufferViews": views,
        "buffers": [{"byteLength": offset}],
    }
    json_chunk = _pad(json.dumps(gltf).encode(), b" ")
    binary = b"".join(chunks)
    total = 12 + 8 + len(json_chunk) + 8 + len(binary)
    data = (
        struct.pack("<4sII", b"glTF", 2, total)
        + struct.pack("<I4s", len(json_chunk), b"JSON")
        + json_chunk
        + struct.pack("<I4s", len(binary), b"BIN\x00")
        + binary
    )
    write_bytes(path, data)
    return Path(path)


def read_glb(path: str | os.PathLike) -> tuple[dict, bytes]:
    """The JSON and the binary chunk of a .glb (for checks)."""
    data = Path(path).read_bytes()
    magic, version, length = struct.unpack("<4sII", data[:12])
    if magic != b"glTF" or version != 2 or length != len(data):
        raise ValueError(f"{path} is not a glTF 2.0 binary")
    json_length = struct.unpack("<I", data[12:16])[0]
    gltf = json.loads(data[20 : 20 + json_length])
    binary = data[20 + json_length + 8 :]
    return gltf, binary
