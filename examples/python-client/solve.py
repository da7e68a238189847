#!/usr/bin/python3
"""solve.py ADDRESS: asks a neuroposed daemon for the pose of a cube seen by a camera, with two
of its twelve correspondences wrong, and prints the answer as one JSON line.

Install the client first: python3 -m venv --system-site-packages V &&
V/bin/pip install --no-build-isolation ./python (then run this with V/bin/python)."""
import json
import sys

import numpy as np

try:
    import neuropose
except ImportError:
    sys.exit("solve.py: the neuropose package is not installed "
             "(pip install --no-build-isolation ./python)")


def cube_problem() -> neuropose.Problem:
    K = np.array([[600.0, 0, 320], [0, 600, 240], [0, 0, 1]])
    a, b = 0.4, -0.3  # about y, then about x
    Ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    Rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    R, t = Ry @ Rx, np.array([0.05, -0.02, 0.8])
    corners = [[x, y, z] for x in (-0.1, 0.1) for y in (-0.1, 0.1) for z in (-0.1, 0.1)]
    X = np.array(corners + [[0, -0.1, -0.1], [0.1, 0, 0.1], [-0.1, 0.1, 0], [0, 0.1, 0.1]])
    camera = (K @ (X @ R.T + t).T).T
    x = camera[:, :2] / camera[:, 2:]
    x[3] += [80, -60]  # two outliers
    x[9] += [-120, 40]
    return neuropose.Problem(K=K, points3d=X, points2d=x, id="cube", threshold_px=4)


def main() -> int:
    if len(sys.argv) != 2:
        print("usage: solve.py HOST:PORT", file=sys.stderr)
        return 2
    try:
        with neuropose.Client(sys.argv[1]) as client:
            result = client.solve(cube_problem())
    except neuropose.StatusError as error:
        print(json.dumps({"ok": False, "code": error.code.name, "error": error.message}))
        return 1
    print(json.dumps({"ok": True, "backend": result.backend, "R": result.R.tolist(),
                      "t": result.t.tolist(), "inliers": result.inliers.tolist(),
                      "energy_j": result.energy.joules, "energy_source": result.energy.source}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
