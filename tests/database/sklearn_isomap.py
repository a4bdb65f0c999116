"""scikit-learn's Isomap of the points in a .npy file, for database/isomap_test.cc.

Usage: /usr/bin/python3 sklearn_isomap.py IN.npy OUT.csv [n_neighbors]
Writes OUT.csv: one row per point, the two embedding coordinates (%.17g).
"""

import sys
import warnings

import numpy as np
from sklearn.manifold import Isomap


def main():
    points = np.load(sys.argv[1]).astype(np.float64)
    neighbours = int(sys.argv[3]) if len(sys.argv) > 3 else 12
    with warnings.catch_warnings():
        # A disconnected neighbour graph is joined with a warning; the test expects that.
        warnings.simplefilter("ignore")
        embedding = Isomap(n_neighbors=neighbours, n_components=2).fit_transform(points)
    np.savetxt(sys.argv[2], embedding, fmt="%.17g", delimiter=",")


if __name__ == "__main__":
    main()
