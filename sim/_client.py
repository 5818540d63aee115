"""A pybullet DIRECT client owned by one object (ArmSim, GroundTruth)."""
import pybullet as pb


class OwnsClient:
    """Disconnects its private client ``self._cid`` on :meth:`close` or garbage collection."""

    _cid = None

    def close(self):
        if self._cid is not None and pb.isConnected(self._cid):
            pb.disconnect(self._cid)
        self._cid = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
