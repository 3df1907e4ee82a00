"""A coarser mesh for small images: vertex clustering (Rossignac & Borrel 1993) that keeps the
texture mapping.

At 128 pixels most of the ICT head's 48,836 triangles are smaller than a pixel, and the
rasteriser's time goes into them. Clustering the vertices on a grid of about a pixel's size
merges them: each cell's vertices become one (the member nearest the cell's mean, so that the
coarse mesh follows any deformation of the fine one by indexing), triangles whose corners fall
into fewer than three cells vanish, and duplicates are dropped.

Textures survive because UV coordinates are kept per texture chart: the triangles are grouped
into charts (connected through corners that share a vertex *and* its UV), and a coarse
corner's UV is that of the fine corner nearest the cell's representative within the
triangle's own chart.
Across a UV seam the geometry stays joined (no cracks) while each side keeps its own texture.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

UV_DIGITS = 5  # corners whose UVs agree to this many decimals share a chart
KEPT_CHARTS = 4  # meshes whose charts are kept (the fits of one model share theirs)
_charts: OrderedDict[bytes, np.ndarray] = OrderedDict()


@dataclass(frozen=True)
class LevelOfDetail:
    """A coarse version of a mesh: ``vertices[representatives]`` with ``triangles``."""

    representatives: np.ndarray  # (M,) indices into the fine vertex array
    triangles: np.ndarray  # (T', 3) int32 into the representatives
    corner_uv: np.ndarray  # (T', 3, 2) float32
    source: np.ndarray  # (T',) the fine triangle each coarse one came from (in fine order)


def texture_charts(triangles: np.ndarray, corner_uv: np.ndarray) -> np.ndarray:
    """The chart (connected texture island) of each triangle, (T,) int."""
    t = len(triangles)
    keys = np.concatenate(
        [
            triangles.reshape(-1, 1).astype(np.float64),
            np.round(corner_uv.reshape(-1, 2), UV_DIGITS),
        ],
        axis=1,
    )
    _, corner_id = np.unique(keys, axis=0, return_inverse=True)
    corner_id = corner_id.ravel()
    owner = np.repeat(np.arange(t), 3)
    # triangles and corner ids as one bipartite graph: components are the charts
    n = t + corner_id.max() + 1
    graph = coo_matrix((np.ones(3 * t), (owner, t + corner_id)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return labels[:t]


def charts_of(triangles: np.ndarray, corner_uv: np.ndarray) -> np.ndarray:
    """:func:`texture_charts`, kept for the last few meshes by their content: the faces of
    one model (each fit's asset) share the topology and UVs, so their charts are found once."""
    digest = hashlib.blake2b(np.ascontiguousarray(triangles).tobytes(), digest_size=16)
    digest.update(np.ascontiguousarray(corner_uv).tobytes())
    layout = (triangles.shape, triangles.dtype.str, corner_uv.shape, corner_uv.dtype.str)
    key = digest.digest() + repr(layout).encode()
    if key not in _charts:
        _charts[key] = texture_charts(triangles, corner_uv)
        while len(_charts) > KEPT_CHARTS:
            _charts.popitem(last=False)
    _charts.move_to_end(key)
    return _charts[key]


def cluster(
    vertices: np.ndarray,
    triangles: np.ndarray,
    corner_uv: np.ndarray,
    cell: float,
    deltas: np.ndarray | None = None,
) -> LevelOfDetail:
    """Cluster ``vertices`` (N, 3) on a grid of ``cell`` (model units) and remap the mesh.

    ``deltas`` (E, N, 3): the offsets of expressions the mesh will be rendered with. Vertices
    then share a cluster only if their offsets also share a cell of every expression's grid:
    the lips and jaws, which touch in a closed mouth, stay apart and the mouth can open
    (clustered on the neutral shape alone, an open mouth shows triangles stretched across
    it). A rigidly moving region (the chin) keeps its clusters.
    """
    if cell <= 0:
        raise ValueError("the cell size must be positive")
    triangles = np.asarray(triangles, np.int64)
    used = np.unique(triangles)
    grids = [vertices] if deltas is None else [vertices, *deltas]
    cells = np.concatenate([np.floor(g[used] / cell).astype(np.int64) for g in grids], axis=1)
    _, member_cluster = np.unique(cells, axis=0, return_inverse=True)
    member_cluster = member_cluster.ravel()
    m = member_cluster.max() + 1
    counts = np.bincount(member_cluster, minlength=m)
    means = np.stack([np.bincount(member_cluster, vertices[used, k], m) for k in range(3)], 1)
    means /= counts[:, None]
    distance = np.linalg.norm(vertices[used] - means[member_cluster], axis=1)
    order = np.lexsort((distance, member_cluster))  # per cluster, nearest member first
    first = np.ones(len(order), bool)
    first[1:] = member_cluster[order][1:] != member_cluster[order][:-1]
    representatives = used[order[first]]
    cluster_of = np.full(len(vertices), -1, np.int64)
    cluster_of[used] = member_cluster
    coarse = cluster_of[triangles]
    keep = (
        (coarse[:, 0] != coarse[:, 1])
        & (coarse[:, 1] != coarse[:, 2])
        & (coarse[:, 0] != coarse[:, 2])
    )
    charts = charts_of(triangles, corner_uv)
    # UV of each (cluster, chart): that of the fine corner nearest the representative (a mean
    # of UVs could fall between the islands of one chart, on texels nothing was painted on)
    corner_key = (coarse * (charts.max() + 1) + charts[:, None]).ravel()
    keys, slot = np.unique(corner_key, return_inverse=True)
    fine_vertex = triangles.ravel()
    reach = np.linalg.norm(
        vertices[fine_vertex] - vertices[representatives[coarse.ravel()]], axis=1
    )
    order = np.lexsort((reach, slot))  # per slot, nearest corner first
    head = np.ones(len(order), bool)
    head[1:] = slot[order][1:] != slot[order][:-1]
    nearest = np.empty(len(keys), np.int64)
    nearest[slot[order[head]]] = order[head]
    coarse_uv = corner_uv.reshape(-1, 2)[nearest[slot]].reshape(-1, 3, 2)
    # drop duplicates (the same three clusters in the same order up to rotation)
    kept = np.flatnonzero(keep)
    rolled = coarse[kept]
    start = np.argmin(rolled, axis=1)
    canonical = np.stack([rolled[np.arange(len(kept)), (start + i) % 3] for i in range(3)], 1)
    _, unique_rows = np.unique(canonical, axis=0, return_index=True)
    kept = kept[np.sort(unique_rows)]
    return LevelOfDetail(
        representatives=representatives.astype(np.int64),
        triangles=coarse[kept].astype(np.int32),
        corner_uv=coarse_uv[kept].astype(np.float32),
        source=kept,
    )
