"""Times scikit-learn's Isomap on the points in a .npy file, for isomap_bench.cc.

Usage: /usr/bin/python3 sklearn_isomap_time.py IN.npy [repeats]
Prints the best wall time of Isomap(n_neighbors=12, n_components=2).fit_transform in seconds.
"""

import sys
import time
import warnings

import numpy as np
from sklearn.manifold import Isomap


def main():
    points = np.load(sys.argv[1]).astype(np.float64)
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            Isomap(n_neighbors=12, n_components=2).fit_transform(points)
        best = min(best, time.perf_counter() - start)
    print(f"{best:.6f}")


if __name__ == "__main__":
    main()
