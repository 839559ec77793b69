"""Map scale: build time, bytes per entry, single-query latency (p50 / p99) and recall@1 against exact
search, for the map indexes (einet.online.index) beside a plain NumPy brute force, at growing map sizes.

Descriptors: 256-d, unit norm, made to have the neighbour structure of trained place descriptors rather
than that of random vectors. Places lie along routes: a route is a smooth random walk in a 32-dimensional
subspace (the intrinsic dimension of trained descriptors is low), embedded in 256-d by a random rotation;
each place is visited `visits` times with per-visit noise; a query is a random map entry with 256-d noise of
about its own norm added (then renormalised), far enough from its source that each query has several
near-equal neighbours (the other visits, the next places along the road): the hard case for recall@1 against
exact search. The script prints the ratio of the second to the first neighbour's
distance, for these and, when the learning study's runs exist, for trained OverlapTransformer
descriptors: an easier synthetic set would show a larger ratio.

    python benchmarks/map_scale.py [--sizes 1e4,1e5,1e6] [--queries 200] [--work /tmp/map_scale]
(1e7 entries need about 10 GB of disk for the descriptors and about half an hour of IVF-PQ build on one
core; the HNSW and NumPy rows stop at --max-hnsw and --max-numpy entries: HNSW keeps 2.3 kB an entry in
RAM, 23 GB at 1e7.) The committed table: --sizes 1e4,1e5,1e6,1e7 --max-hnsw 1e6 --threads 1.
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

import faiss
import numpy as np
from harness import print_table, save

DIM, INTRINSIC = 256, 32


def make_descriptors(count: int, queries: int, seed: int = 0, visits: int = 8, chunk: int = 1_000_000,
                     out: Path | None = None):
    """(map (count, 256) float32, maybe memory-mapped at `out`; queries (queries, 256))."""
    rng = np.random.default_rng(seed)
    basis = np.linalg.qr(rng.standard_normal((DIM, INTRINSIC)))[0].T.astype(np.float32)  # (32, 256)
    places = max(1, count // visits)
    store = (np.lib.format.open_memmap(out, mode="w+", dtype=np.float32, shape=(count, DIM)) if out
             else np.empty((count, DIM), np.float32))
    centre_of = rng.integers(0, places, count)
    for start in range(0, places, chunk):  # place centres, route by route, in chunks of bounded memory
        n = min(chunk, places - start)
        route = np.arange(n) // 40  # 40 places a route, each a small step from the last
        walk = np.cumsum(rng.standard_normal((n, INTRINSIC)).astype(np.float32) * 0.15, 0)
        origins = rng.standard_normal((route[-1] + 1, INTRINSIC)).astype(np.float32)
        centres = origins[route] + walk - walk[route * 40]
        rows = np.flatnonzero((centre_of >= start) & (centre_of < start + n))
        for part in np.array_split(rows, max(1, len(rows) // chunk)):
            base = centres[centre_of[part] - start] + 0.35 * rng.standard_normal((len(part), INTRINSIC))
            vectors = base.astype(np.float32) @ basis + 0.02 * rng.standard_normal((len(part), DIM))
            store[part] = vectors / np.linalg.norm(vectors, axis=1, keepdims=True)
    picks = rng.integers(0, count, queries)
    noisy = np.asarray(store[picks]) + 0.06 * rng.standard_normal((queries, DIM)).astype(np.float32)
    return store, (noisy / np.linalg.norm(noisy, axis=1, keepdims=True)).astype(np.float32)


def neighbour_ratio(database: np.ndarray, queries: np.ndarray) -> float:
    """Median over queries of d2 / d1, the second and first nearest neighbour's distances."""
    index = faiss.IndexFlatL2(database.shape[1])
    index.add(np.ascontiguousarray(database, np.float32))
    d, _ = index.search(np.ascontiguousarray(queries, np.float32), 2)
    return float(np.median(np.sqrt(d[:, 1]) / np.maximum(np.sqrt(d[:, 0]), 1e-9)))


def trained_ratio() -> float | None:
    """The same ratio for trained OT descriptors of the learning study (database vs test queries)."""
    from einet.experiments.workspace import Workspace
    from einet.runs import Run

    found = Run(Workspace(Path("data/learning")).run("ot", 0)).eval_dir("test") / "descriptors.npz"
    if not found.is_file():
        return None
    with np.load(found) as data:
        vectors = data["descriptors"]
    rng = np.random.default_rng(0)
    pick = rng.permutation(len(vectors))
    return neighbour_ratio(vectors[pick[200:]], vectors[pick[:200]])


def timed_queries(search, queries: np.ndarray) -> tuple[np.ndarray, list[float]]:
    ids, times = [], []
    for q in queries:
        start = time.perf_counter()
        _, i = search(q[None])
        times.append(1000 * (time.perf_counter() - start))
        ids.append(int(i[0, 0]))
    return np.array(ids), times


def numpy_search(vectors: np.ndarray):
    def search(q):
        best, best_d = -1, np.inf
        for start in range(0, len(vectors), 1_000_000):  # chunks: the map may be memory-mapped
            block = np.asarray(vectors[start:start + 1_000_000])
            d = ((block - q) ** 2).sum(1)
            j = int(d.argmin())
            if d[j] < best_d:
                best, best_d = start + j, d[j]
        return np.array([[best_d]]), np.array([[best]])
    return search


def main(argv=None) -> dict:
    from einet.online.index import FaissBackend, index_params

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", default="1e4,1e5,1e6", help="comma-separated map sizes")
    parser.add_argument("--queries", type=int, default=200, help="single queries timed per index")
    parser.add_argument("--max-hnsw", type=float, default=1e6, help="largest map given an HNSW index")
    parser.add_argument("--max-numpy", type=float, default=1e6, help="largest map searched by NumPy")
    parser.add_argument("--work", type=Path, default=Path("/tmp/map_scale"), help="where large maps live")
    parser.add_argument("--threads", type=int, default=0, help="faiss threads (0: faiss' default)")
    parser.add_argument("--out", type=Path, default=None, help="JSON path (default: benchmarks/results/)")
    args = parser.parse_args(argv)
    if args.threads:
        faiss.omp_set_num_threads(args.threads)
    sizes = [int(float(s)) for s in args.sizes.split(",")]
    rows, results = [], []
    synthetic_ratio = None
    for size in sizes:
        args.work.mkdir(parents=True, exist_ok=True)
        path = args.work / f"descriptors-{size}.npy"
        vectors, queries = make_descriptors(size, args.queries, out=path if size > 1_000_000 else None)
        if synthetic_ratio is None:
            synthetic_ratio = neighbour_ratio(vectors, queries)
        exact_ids = None
        kinds = ["exact", "ivfpq"] + (["hnsw"] if size <= args.max_hnsw else [])
        for kind in kinds + (["numpy"] if size <= args.max_numpy else []):
            start = time.perf_counter()
            if kind == "numpy":
                search, index_bytes = numpy_search(vectors), 0
            else:
                backend = FaissBackend(kind, index_params(kind, None, size, DIM), DIM)
                backend.add(vectors, vectors)
                folder = args.work / f"{kind}-{size}"
                folder.mkdir(exist_ok=True)
                index_bytes = sum((folder / f).stat().st_size for f in backend.save(folder))
                shutil.rmtree(folder)

                def search(q, backend=backend):
                    return backend.search(q, 1)
            build = time.perf_counter() - start
            ids, times = timed_queries(search, queries)
            if kind == "exact":
                exact_ids = ids
            recall = float(np.mean(ids == exact_ids)) if exact_ids is not None else float("nan")
            per_entry = DIM * 4 + index_bytes / size  # the float32 descriptors are always kept (re-ranking)
            entry = {"size": size, "index": kind, "build_s": build, "bytes_per_entry": per_entry,
                     "p50_ms": float(np.percentile(times, 50)), "p99_ms": float(np.percentile(times, 99)),
                     "recall_at_1_vs_exact": recall}
            results.append(entry)
            rows.append([f"{size:,}", kind, f"{build:.1f}", f"{per_entry:.0f}", f"{entry['p50_ms']:.2f}",
                         f"{entry['p99_ms']:.2f}", f"{recall:.3f}"])
            print(rows[-1], flush=True)
            search = backend = None  # an exact 1e7 index holds 10 GB: free it before the next is built
        del vectors
        path.unlink(missing_ok=True)
    print_table(f"Map scale: {DIM}-d descriptors, {args.queries} single queries per index, faiss "
                f"{faiss.__version__}, {faiss.omp_get_max_threads()} threads",
                ["entries", "index", "build s", "bytes/entry", "p50 ms", "p99 ms", "recall@1 vs exact"], rows)
    real = trained_ratio()
    print(f"median d2/d1 (second / first neighbour distance): synthetic {synthetic_ratio:.3f}"
          + (f", trained OT descriptors {real:.3f}" if real else ""))
    payload = {"results": results, "neighbour_ratio": {"synthetic": synthetic_ratio, "trained_ot": real},
               "queries": args.queries}
    print(f"written {save('map_scale', payload, args.out)}")
    return payload


if __name__ == "__main__":
    main()
