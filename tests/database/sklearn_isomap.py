"""scikit-learn's Isomap of the points in .npy files, for database/isomap_test.cc.

Usage: /usr/bin/python3 sklearn_isomap.py IN.npy OUT.csv [IN.npy OUT.csv ...]
For each pair, writes OUT.csv: one row per point of IN.npy, the two coordinates of
Isomap(n_neighbors=12, n_components=2).fit_transform (%.17g). Several pairs share one start of
Python and scikit-learn (about a second).
"""

import sys
import warnings

import numpy as np
from sklearn.manifold import Isomap


def main():
    arguments = sys.argv[1:]
    if not arguments or len(arguments) % 2:
        sys.exit(__doc__)
    for source, target in zip(arguments[0::2], arguments[1::2]):
        points = np.load(source).astype(np.float64)
        with warnings.catch_warnings():
            # A disconnected neighbour graph is joined with a warning; the tests expect that.
            warnings.simplefilter("ignore")
            embedding = Isomap(n_neighbors=12, n_components=2).fit_transform(points)
        np.savetxt(target, embedding, fmt="%.17g", delimiter=",")


if __name__ == "__main__":
    main()
