"""scikit-learn's Isomap of a cluster written by `efase db export`.

usage: sklearn_isomap_csv.py DIR/frames.csv OUT.csv
Reads the coefficient columns c0..cK-1, embeds them with Isomap(n_neighbors=12,
n_components=2) and writes x,y per row (the same order).
"""
import csv
import sys

import numpy as np
from sklearn.manifold import Isomap


def main() -> None:
    with open(sys.argv[1], newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    columns = [i for i, name in enumerate(header) if name.startswith("c")]
    x = np.array([[float(r[i]) for i in columns] for r in body])
    y = Isomap(n_neighbors=12, n_components=2).fit_transform(x)
    with open(sys.argv[2], "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["x", "y"])
        w.writerows(y.tolist())


if __name__ == "__main__":
    main()
