"""Client of neuroposed, the neuromorphic pose estimation service.

    import neuropose
    with neuropose.Client("127.0.0.1:50051") as client:
        result = client.solve(neuropose.Problem(K=K, points3d=X, points2d=x), backend="loihi2")
        result.R, result.t, result.inliers, result.energy

neuropose.aio.AsyncClient has the same calls for asyncio. Errors raise StatusError with the
daemon's gRPC code and message; a malformed problem is refused before sending, in the words
the daemon uses for it.
"""
from importlib import metadata as _metadata

from neuropose._wire import Energy, Events, Problem, Result, StatusError
from neuropose.client import Client

try:
    __version__ = _metadata.version("neuropose")
except _metadata.PackageNotFoundError:  # imported from the source tree, not installed
    __version__ = "0+unknown"

__all__ = ["Client", "Energy", "Events", "Problem", "Result", "StatusError", "__version__"]
