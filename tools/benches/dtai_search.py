"""dtaidistance 2.5.1's subsequence_search over every window of every motion, for the dbpath
benchmark (tools/benches/dbpath.rs writes the inputs).

Inputs in DIR: data.f64 (every motion's rows, frame-major, WIDTH channels, the columns and
weights mocapdb compares), offsets.u64 (the first row of each motion, and the total), and
queries.txt (motion index, start, end per line). Each query searches every window of the
query's length of every motion (the query's own overlapping windows left out, as mocapdb does),
with dtaidistance's C dtw_ndim, band window = r + 1 for mocapdb's radius r = ceil(10% n), and
early abandoning against the 10th best distance so far (max_dist), the search's own rule. It
prints the seconds of each query and its best distance.
"""
import math
import sys
import time

import numpy as np
from dtaidistance.subsequence.subsequencesearch import SubsequenceSearch


def windows(data, offsets, n, own, a, b):
    for m in range(len(offsets) - 1):
        first, end = int(offsets[m]), int(offsets[m + 1])
        for s in range(first, end - n + 1):
            if m == own and (s - first) < b and a < (s - first) + n:
                continue
            yield data[s:s + n]


def main():
    d, width = sys.argv[1], int(sys.argv[2])
    data = np.fromfile(f"{d}/data.f64", dtype="<f8").reshape(-1, width)
    offsets = np.fromfile(f"{d}/offsets.u64", dtype="<u8")
    for line in open(f"{d}/queries.txt"):
        own, a, b = map(int, line.split())
        first = int(offsets[own])
        q = np.ascontiguousarray(data[first + a:first + b])
        n = b - a
        r = math.ceil(0.1 * n)
        t0 = time.perf_counter()
        search = SubsequenceSearch(q, windows(data, offsets, n, own, a, b),
                                   dists_options={"window": r + 1}, use_c=True, use_ndim=True)
        best = search.align(k=10)
        secs = time.perf_counter() - t0
        print(f"seconds {secs:.3f}")
        print(f"top1 {best[0][0]:.6f} (query {own} [{a}:{b}])")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
