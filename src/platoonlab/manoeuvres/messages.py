"""Manoeuvre messages carried by the beacons (docs/manoeuvres.md, "Messages over the beacon channel").

Each vehicle's beacon of step g carries the message it had at g: (type, addressee, the
formation version it knows, a nonce: a request's own, echoed by the answer to it, so a
replayed answer to an earlier request is told apart). The ring keeps those per step like the state history, so
a beacon delivered late carries the message of its generation step, not the newest.
"""

from __future__ import annotations

import numpy as np

(NONE, REQUEST, ACCEPT, IN_POSITION, COMMIT, DONE, ABORT, LEAVE, LEFT, SPLIT, OPEN_GAP, GAP_READY, LANE_CHANGE,
 REJECT) = range(14)
NAMES = ("none", "request", "accept", "in-position", "commit", "done", "abort", "leave", "left", "split", "open-gap",
         "gap-ready", "lane-change", "reject")
TYPE, TO, VERSION, NONCE = range(4)


class MessageRing:
    """(depth, B, N, 4) messages of the last ``depth`` steps, written before each step's beacons."""

    def __init__(self, depth: int, n_runs: int, n: int):
        self.depth = depth
        self.buffer = np.zeros((depth, n_runs, n, 4), np.int64)
        self.buffer[..., TO] = -1

    def write(self, k: int, kind: np.ndarray, to: np.ndarray, version: np.ndarray, nonce=0) -> None:
        slot = self.buffer[k % self.depth]
        slot[..., TYPE], slot[..., TO], slot[..., VERSION], slot[..., NONCE] = kind, to, version, nonce

    def delivered(self, gen_step: np.ndarray, previous: np.ndarray, sender: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Messages of the beacons delivered this step: (B, E) bool 'a new beacon arrived on
        link e' and (B, E, 4) the message it carries (meaningless where nothing arrived)."""
        arrived = gen_step != previous
        runs = np.arange(gen_step.shape[0])[:, None]
        return arrived, self.buffer[gen_step % self.depth, runs, sender[None, :]]


def inbox(arrived: np.ndarray, message: np.ndarray, receiver: np.ndarray, sender: np.ndarray,
          n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(B, N, N) type of the message delivered this step from j to i and addressed to i
    (NONE where none), (B, N, N) its nonce, and (B, N) the highest formation version each
    receiver heard (-1: none)."""
    n_runs = arrived.shape[0]
    box = np.zeros((n_runs, n, n), np.int64)
    nonce = np.zeros((n_runs, n, n), np.int64)
    to_me = arrived & (message[..., TO] == receiver[None, :])
    runs, edges = np.nonzero(to_me)
    box[runs, receiver[edges], sender[edges]] = message[runs, edges, TYPE]
    nonce[runs, receiver[edges], sender[edges]] = message[runs, edges, NONCE]
    version = np.where(arrived, message[..., VERSION], -1)
    if receiver.size == n * (n - 1) and np.array_equal(receiver, np.repeat(np.arange(n), n - 1)):
        heard = version.reshape(n_runs, n, n - 1).max(axis=2)  # the full graph, receiver-major (loop.full_graph)
    else:
        heard = np.full((n_runs, n), -1, np.int64)
        np.maximum.at(heard, (np.repeat(np.arange(n_runs), receiver.size), np.tile(receiver, n_runs)),
                      version.ravel())
    return box, nonce, heard
