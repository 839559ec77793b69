"""Nearest-neighbour search behind one small interface, so that a map can live in faiss or in a vector
database that scales past one machine.

Every backend answers `search(queries, k) -> (squared L2 distances, row ids)` over the map's descriptors:
- `exact` (default): faiss IndexFlatL2, brute force, exact;
- `hnsw`: faiss IndexHNSWFlat (graph search; M, ef_construction, ef_search);
- `ivfpq`: faiss IndexIVFPQ (nlist inverted lists, k-means trained on train_per_list points each; m
  sub-quantisers of nbits; nprobe lists searched), its `rerank` best candidates re-ranked with exact
  distances from the map's float32 descriptors;
- `qdrant`: a Qdrant collection (Euclidean), embedded in the map folder (qdrant-client's local mode) or on a
  server (`url`), for maps that outgrow one machine.
Backends write their files into a folder with faiss' or Qdrant's own formats (no pickle).
"""

from __future__ import annotations

import math
from pathlib import Path

import faiss
import numpy as np

from ..errors import EINetError

KINDS = ("exact", "hnsw", "ivfpq", "qdrant")
DEFAULTS = {"exact": {}, "hnsw": {"M": 32, "ef_construction": 80, "ef_search": 96},
            # nlist 0: 4 sqrt(N). k-means trains on train_per_list points per list: faiss' cap is 256; 64 (above
            # its minimum of 39) quarters the k-means work of a large map, and re-ranking keeps recall
            # (benchmarks/map_scale.py measures it).
            "ivfpq": {"nlist": 0, "m": 32, "nbits": 8, "nprobe": 32, "rerank": 100, "train_per_list": 64},
            "qdrant": {"collection": "einet", "url": None}}
INDEX_FILE = "index.faiss"
# The smallest value of each integer option (faiss aborts the process, or grows without bound, below them;
# 39 points per k-means centroid is faiss' own minimum) and the largest where there is one.
RANGES = {"M": (2, 512), "ef_construction": (1, None), "ef_search": (1, None), "nlist": (0, None), "m": (1, None),
          "nbits": (1, 16), "nprobe": (1, None), "rerank": (1, None), "train_per_list": (39, None)}


def check_index_options(kind: str, params: dict | None) -> dict:
    """The options of index `kind` with its defaults, every one of the right type and in range: checked before
    any frame is described. EINetError naming the option and its range otherwise."""
    if kind not in KINDS:
        raise EINetError(f"unknown index {kind!r}; choose one of {', '.join(KINDS)}")
    unknown = sorted(set(params or {}) - set(DEFAULTS[kind]))
    if unknown:
        raise EINetError(f"index {kind}: unknown parameter(s) {unknown}; known: {sorted(DEFAULTS[kind])}")
    out = {**DEFAULTS[kind], **(params or {})}
    for name, value in out.items():
        if name in RANGES:
            low, high = RANGES[name]
            if isinstance(value, bool) or not isinstance(value, int) or value < low or (high and value > high):
                limits = f">= {low}" + (f" and <= {high}" if high else "")
                raise EINetError(f"index {kind}: {name}={value!r} must be an integer {limits}")
    if kind == "qdrant":
        if not (isinstance(out["collection"], str) and out["collection"].replace("_", "").replace("-", "").isalnum()):
            raise EINetError(f"index qdrant: collection={out['collection']!r} must be a name of letters, digits, _ "
                             "and -")
        if out["url"] is not None and not (isinstance(out["url"], str) and out["url"].startswith(("http://",
                                                                                                   "https://"))):
            raise EINetError(f"index qdrant: url={out['url']!r} must start with http:// or https://")
    return out


def index_params(kind: str, params: dict | None, count: int, dim: int) -> dict:
    """The backend's parameters with defaults filled in and sizes fitted to the map (recorded in the manifest)."""
    out = check_index_options(kind, params)
    if kind == "ivfpq":
        out["nlist"] = int(out["nlist"] or max(1, min(round(4 * math.sqrt(count)), count // 39)))
        # faiss wants 39 training points per k-means centroid: fewer bits on small maps.
        out["nbits"] = int(min(out["nbits"], max(1, int(math.log2(max(count, 78) / 39)))))
        while dim % out["m"]:
            out["m"] //= 2
    return out


class FaissBackend:
    """exact, hnsw or ivfpq over the rows of `vectors` (the map's descriptors, float32, maybe memory-mapped)."""

    def __init__(self, kind: str, params: dict, dim: int, index=None, vectors: np.ndarray | None = None):
        self.kind, self.params, self.dim = kind, params, dim
        self.vectors = vectors
        self.index = index if index is not None else self._empty()
        self._tune()

    def _empty(self):
        p = self.params
        if self.kind == "exact":
            return faiss.IndexFlatL2(self.dim)
        if self.kind == "hnsw":
            index = faiss.IndexHNSWFlat(self.dim, p["M"])
            index.hnsw.efConstruction = p["ef_construction"]
            return index
        quantizer = faiss.IndexFlatL2(self.dim)
        return faiss.IndexIVFPQ(quantizer, self.dim, p["nlist"], p["m"], p["nbits"])

    def _tune(self):
        if self.kind == "hnsw":
            self.index.hnsw.efSearch = self.params["ef_search"]
        elif self.kind == "ivfpq":
            self.index.nprobe = self.params["nprobe"]

    def add(self, vectors: np.ndarray, all_vectors: np.ndarray) -> None:
        """Index `vectors` (the new rows); `all_vectors`: every row of the map after the addition."""
        if not self.index.is_trained:
            size = self.params["train_per_list"] * self.params["nlist"]
            picks = np.sort(np.random.default_rng(0).permutation(len(vectors))[:size])  # sorted: memory-mapped reads
            sample = vectors[picks]
            self.index.train(np.ascontiguousarray(sample, np.float32))
        for start in range(0, len(vectors), 100_000):  # bounded memory for maps bigger than RAM
            self.index.add(np.ascontiguousarray(vectors[start:start + 100_000], np.float32))
        self.vectors = all_vectors

    def search(self, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        queries = np.ascontiguousarray(queries, np.float32)
        k = min(k, self.index.ntotal)
        if self.kind != "ivfpq":
            return self.index.search(queries, k)
        _, candidates = self.index.search(queries, max(k, self.params["rerank"]))
        return exact_rerank(self.vectors, queries, candidates, k)

    def save(self, folder: Path) -> list[str]:
        if self.kind == "exact":
            return []  # rebuilt from the descriptors when the map opens
        faiss.write_index(self.index, str(folder / INDEX_FILE))
        return [INDEX_FILE]

    @classmethod
    def open(cls, folder: Path, kind: str, params: dict, vectors: np.ndarray) -> FaissBackend:
        dim = vectors.shape[1]
        if kind == "exact":
            backend = cls(kind, params, dim, vectors=vectors)
            backend.add(vectors, vectors)
            return backend
        return cls(kind, params, dim, index=faiss.read_index(str(folder / INDEX_FILE)), vectors=vectors)


def exact_rerank(vectors: np.ndarray, queries: np.ndarray, candidates: np.ndarray, k: int):
    """The k nearest of each query's candidate rows (-1 = none), by exact squared L2 distance."""
    dist = np.full(candidates.shape, np.inf, np.float32)
    for q, row in enumerate(candidates):
        ok = row >= 0
        ids = row[ok]
        order = np.argsort(ids)  # sorted reads from a memory-mapped file
        picked = np.asarray(vectors[ids[order]], np.float32)
        d = ((picked - queries[q]) ** 2).sum(1)
        dist[q, np.flatnonzero(ok)[order]] = d
    best = np.argsort(dist, axis=1, kind="stable")[:, :k]
    out_d = np.take_along_axis(dist, best, 1)
    out_i = np.where(np.isfinite(out_d), np.take_along_axis(candidates, best, 1), -1)
    return out_d, out_i


class QdrantBackend:
    """A Qdrant collection: embedded in `folder` (local mode) or on the server at params["url"]."""

    def __init__(self, client, params: dict, dim: int):
        self.kind, self.params, self.dim, self.client = "qdrant", params, dim, client
        where = params.get("url") or "the embedded Qdrant"
        try:
            exists = client.collection_exists(params["collection"])
            self.count = client.count(params["collection"]).count if exists else 0
        except Exception as err:  # a closed port, a server that is not Qdrant
            raise EINetError(f"Qdrant at {where}: cannot reach collection {params['collection']!r} "
                             f"({type(err).__name__}: {err})") from None
        self.exists = exists

    @staticmethod
    def _client(folder: Path, params: dict):
        try:
            from qdrant_client import QdrantClient
        except ImportError:
            raise EINetError("the qdrant index needs qdrant-client: pip install 'einet[qdrant]'") from None
        if params.get("url"):
            return QdrantClient(url=params["url"])
        try:
            return QdrantClient(path=str(folder / "qdrant"))
        except RuntimeError as err:
            if "already accessed" not in str(err):
                raise
            raise EINetError(f"{folder / 'qdrant'}: the map's embedded Qdrant is open in another process (embedded "
                             "Qdrant allows one at a time); wait for it, or serve the map from a Qdrant server "
                             "(--index-option url=http://host:6333)") from None

    @classmethod
    def create(cls, folder: Path, params: dict, dim: int) -> QdrantBackend:
        from qdrant_client import models

        client = cls._client(folder, params)
        if client.collection_exists(params["collection"]):
            client.delete_collection(params["collection"])
        client.create_collection(params["collection"],
                                 vectors_config=models.VectorParams(size=dim, distance=models.Distance.EUCLID))
        return cls(client, params, dim)

    def add(self, vectors: np.ndarray, all_vectors: np.ndarray) -> None:
        from qdrant_client import models

        for start in range(0, len(vectors), 1000):
            chunk = np.asarray(vectors[start:start + 1000], np.float32)
            ids = range(self.count + start, self.count + start + len(chunk))
            self.client.upsert(self.params["collection"], models.Batch(ids=list(ids), vectors=chunk.tolist()))
        self.count += len(vectors)

    def search(self, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        dist = np.full((len(queries), k), np.inf, np.float32)
        ids = np.full((len(queries), k), -1, np.int64)
        for q, vector in enumerate(np.asarray(queries, np.float32)):
            hits = self.client.query_points(self.params["collection"], query=vector.tolist(), limit=k).points
            for j, hit in enumerate(hits):
                dist[q, j], ids[q, j] = hit.score ** 2, hit.id  # Qdrant's Euclid score is the distance
        return dist, ids

    def save(self, folder: Path) -> list[str]:
        self.client.close()  # local mode writes its folder as it goes
        return []

    @classmethod
    def open(cls, folder: Path, params: dict, dim: int, count: int | None = None) -> QdrantBackend:
        """The collection of a written map; with `count`, checked to hold that many points (a deleted
        embedded folder or another map's collection is refused)."""
        if not params.get("url") and not (folder / "qdrant").is_dir():
            raise EINetError(f"{folder / 'qdrant'}: the map's embedded Qdrant folder is missing")
        backend = cls(cls._client(folder, params), params, dim)
        if count is not None and (not backend.exists or backend.count != count):
            held = backend.count if backend.exists else "no such collection"
            backend.client.close()
            raise EINetError(f"Qdrant collection {params['collection']!r} of {folder}: {held} points where the map "
                             f"holds {count} (deleted, or another map's collection)")
        return backend


def new_backend(folder: Path, kind: str, params: dict, dim: int):
    return QdrantBackend.create(folder, params, dim) if kind == "qdrant" else FaissBackend(kind, params, dim)


def open_backend(folder: Path, kind: str, params: dict, vectors: np.ndarray):
    if kind == "qdrant":
        return QdrantBackend.open(folder, params, vectors.shape[1], count=len(vectors))
    return FaissBackend.open(folder, kind, params, vectors)
