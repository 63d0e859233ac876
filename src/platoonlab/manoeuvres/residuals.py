"""The residuals of manoeuvre messages (docs/manoeuvres.md, "Detecting forged manoeuvre
messages", eqs. 6-8): how far what a message claims lies from what its receiver knows by
itself. Written once: the protocol's checks refuse a message whose residual exceeds its
threshold (protocol.supervise), and the detector raises an alarm on the same residual
(detection.screen), so what is refused and what is an alarm cannot drift apart.
"""

from __future__ import annotations

from ..core.kernels import kernel


@kernel
def request_residual(requester, receiver):
    """Eq. (6): the distance from the receiver to the requester as the receiver knows it
    (``requester``: its beacon moved on by its speed over the age, protocol.beacon_position)
    [m]; threshold: the request range."""
    return abs(requester - receiver)


@kernel
def gap_residual(front, front_length, back, opened):
    """Eq. (7): how much the bumper gap between vehicle ``front`` (its rear at front -
    front_length) and vehicle ``back``, both where the receiver knows them, falls short of
    the ``opened`` gap a GAP_READY claims [m]; threshold: the gap tolerance."""
    return opened - (front - front_length - back)


@kernel
def nonce_residual(answer, request):
    """Eq. (8): the difference between an answer's nonce and its receiver's request's (0:
    the echo); threshold: 0 (nonces are integers, an honest answer echoes its request's exactly)."""
    return float(abs(answer - request))
