"""The camera's chain to the controller: lost frames, wrong matches and the latency.

CameraChain stamps each exposure's detections with its time and corrupts them
(core.chain); the frame then reaches the controller camera.latency later, through
Drake's DiscreteTimeDelay. Read by the controller's update at the same instants, a
DiscreteTimeDelay of s steps delays by s + 1 periods (its output at an instant is the
one before its own update there), so a latency of d periods is a delay of d - 1 steps;
its zero initial output is a frame that has not arrived.
"""

import numpy as np
from pydrake.systems.framework import DiagramBuilder, LeafSystem, OutputPort
from pydrake.systems.primitives import DiscreteTimeDelay

from drake_vs.core.camera import STAMP, stamped
from drake_vs.core.chain import CHAIN_STREAM, corrupt


class CameraChain(LeafSystem):
    """Input ``detections`` (3n, camera.split_measurement) at the exposure. Outputs
    ``frame`` (3n + STAMP): the detections with their exposure time, corrupted
    (core.chain.corrupt); and ``faults`` (1 + n): 1 if the frame is lost, then 1 for each
    wrong match. Deterministic in (seed, time)."""

    def __init__(self, n: int, width: float, height: float, outliers: float, drop: float, seed: int):
        super().__init__()
        self._n, self._size, self._rates, self._seed = n, (float(width), float(height)), (outliers, drop), int(seed)
        self._detections = self.DeclareVectorInputPort("detections", 3 * n)
        frame = self.DeclareVectorOutputPort("frame", 3 * n + STAMP, self._calc_frame)
        faults = self.DeclareVectorOutputPort("faults", 1 + n, self._calc_faults)
        self._frame, self._faults = frame, faults

    def _corrupted(self, context):
        t, detections = context.get_time(), self._detections.Eval(context)
        if not any(self._rates):  # a perfect chain draws nothing
            return stamped(detections, t), False, np.zeros(self._n, bool)
        rng = np.random.default_rng((self._seed, round(t * 1e6), CHAIN_STREAM))
        return corrupt(detections, t, rng, *self._size, *self._rates)

    def _calc_frame(self, context, output):
        output.SetFromVector(self._corrupted(context)[0])

    def _calc_faults(self, context, output):
        _, dropped, wrong = self._corrupted(context)
        output.SetFromVector(np.concatenate(([float(dropped)], wrong)))


def add_camera_chain(
    builder: DiagramBuilder, detections: OutputPort, s, period: float
) -> tuple[OutputPort, OutputPort | None]:
    """The chain after a camera's ``detections`` port, for scenario s: returns the
    ``measurement`` port the controller reads (3n + STAMP) and the ``faults`` port (1 + n).
    A perfect chain (no latency, no loss, no wrong match) is no system: the detections
    themselves (3n, a frame exposed and arriving at each tick), and no faults port."""
    cam = s.camera
    n = len(s.target.points)
    latency = round(cam.latency / period)
    if latency == 0 and not cam.frame_drop and not cam.outliers:
        return detections, None
    chain = CameraChain(n, cam.width, cam.height, cam.outliers, cam.frame_drop, s.simulation.seed)
    chain = builder.AddNamedSystem("camera_chain", chain)
    builder.Connect(detections, chain.get_input_port())
    if latency == 0:
        return chain.GetOutputPort("frame"), chain.GetOutputPort("faults")
    delay = builder.AddNamedSystem("latency", DiscreteTimeDelay(period, latency - 1, 3 * n + STAMP))
    builder.Connect(chain.GetOutputPort("frame"), delay.get_input_port())
    return delay.get_output_port(), chain.GetOutputPort("faults")
