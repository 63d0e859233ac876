"""Manoeuvre messages carried by the beacons (docs/manoeuvres.md, "Messages over the beacon channel").

Each vehicle's beacon of step g carries the message it had at g: (type, addressee, the
formation version it knows, a nonce: a request's own, echoed by the answer to it, so a
replayed answer to an earlier request is told apart), and the identities its sender
accuses of forging (its set M, a bit per vehicle: detection.py). The ring keeps those per
step like the state history, so a beacon delivered late carries the message of its
generation step, not the newest. FORGED marks a message an attack put in place of its
sender's: the simulation's ground truth, read only to score the detector's alarms.

The ring of one run is (depth, N, 6), slot g % depth holding step g's messages (as the
state history holds step g's states); the compiled tick (manoeuvres/tick.py) writes it
and reads it with the parts below.
"""

from __future__ import annotations

import numpy as np

from ..core.kernels import part

(NONE, REQUEST, ACCEPT, IN_POSITION, COMMIT, DONE, ABORT, LEAVE, LEFT, SPLIT, OPEN_GAP, GAP_READY, LANE_CHANGE,
 REJECT) = range(14)
NAMES = ("none", "request", "accept", "in-position", "commit", "done", "abort", "leave", "left", "split", "open-gap",
         "gap-ready", "lane-change", "reject")
TYPE, TO, VERSION, NONCE, ACCUSED, FORGED = range(6)


@part
def write(ring, slot, i, kind, to, version, nonce, accused, forged):
    """Vehicle i's message of the step held in ``slot``."""
    m = ring[slot, i]
    m[TYPE], m[TO], m[VERSION], m[NONCE], m[ACCUSED], m[FORGED] = kind, to, version, nonce, accused, forged


@part
def receive(ring, slot, sender, receiver, box, nonce_box, got, heard, accusations):
    """A beacon of ``sender`` generated at the step in ``slot`` reaches ``receiver``: the
    message it carries lands in box[receiver, sender] (its type) and nonce_box if it is
    addressed to the receiver (counted in got[receiver]), the formation version it names
    raises heard[receiver] (-1: none heard), and the sender's accusations replace
    accusations[receiver, sender] (every beacon carries them, whoever it is addressed to).
    Returns whether a message (not NONE) landed."""
    m = ring[slot, sender]
    if m[VERSION] > heard[receiver]:
        heard[receiver] = m[VERSION]
    accusations[receiver, sender] = m[ACCUSED]
    if m[TO] != receiver:
        return False
    box[receiver, sender] = m[TYPE]
    nonce_box[receiver, sender] = m[NONCE]
    got[receiver] += 1
    return m[TYPE] != NONE


def empty_ring(depth: int, n_runs: int, n: int) -> np.ndarray:
    """(B, depth, N, 6) rings, no message (addressed to nobody, -1), no accusation."""
    ring = np.zeros((n_runs, depth, n, 6), np.int64)
    ring[..., TO] = -1
    return ring
