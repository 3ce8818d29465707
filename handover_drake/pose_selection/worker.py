"""A second process solving Eq. 9 for half of the candidates (PoseSelectionConfig.workers 2).

Drake's kinematic constraints are not thread-safe and Solve holds the GIL, so the parallel
solves run in a spawned process with its own :class:`.ik.TwoArmChain`; the results are the
same as in-process solves from the same start (to rounding: a few pre-solves step through
Drake's kinematics, more through numpy's).
"""

import multiprocessing
import weakref
from multiprocessing.connection import Connection

import numpy as np

from handover_drake.pose_selection.config import IkConfig
from handover_drake.pose_selection.ik import IkSolution, TwoArmChain


def _serve(connection: Connection, first_hand: str, ik: IkConfig) -> None:
    """The worker's loop: build the chain, then solve each (targets, q_start) until None."""
    chain = TwoArmChain(first_hand, ik)
    connection.send("ready")
    while True:
        message = connection.recv()
        if message is None:
            return
        targets, q_start = message
        connection.send(chain.solve_many(targets, q_start))


class SolverWorker:
    """A second process with its own TwoArmChain, solving half of the candidates."""

    def __init__(self, first_hand: str, ik: IkConfig):
        context = multiprocessing.get_context("spawn")
        self._connection, child = context.Pipe()
        self._process = context.Process(target=_serve, args=(child, first_hand, ik), daemon=True)
        self._process.start()
        child.close()
        if self._connection.recv() != "ready":  # wait for its chain: steady select() timing
            raise RuntimeError("pose selection worker failed to start")
        weakref.finalize(self, SolverWorker._stop, self._connection, self._process)

    @staticmethod
    def _stop(connection: Connection, process: multiprocessing.Process) -> None:
        try:
            connection.send(None)
        except (BrokenPipeError, OSError):
            pass
        process.join(timeout=5)

    def send(self, X_H1Oj: np.ndarray, q_start: np.ndarray) -> None:
        """Start Eq. 9 for these candidate frames (K, 4, 4) from q_start in the worker."""
        self._connection.send((np.asarray(X_H1Oj), np.asarray(q_start, float)))

    def receive(self) -> list[IkSolution]:
        """The worker's IkSolution list for the last :meth:`send`."""
        return self._connection.recv()
