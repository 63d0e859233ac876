"""Cyber-attacks at the three points of the information model (docs/architecture.md): the
payload a sender emits (falsification, replay), the channel (DoS, burst losses, delay injection) and the
actuator (spoofing). Each has a schedule and a target set."""


def split_attacks(attacks: list):
    """(payload, channel, actuator) lists, by where each attack plugs in."""
    from .actuator import Spoofing
    from .channel import Burst, DelayInjection, DenialOfService
    from .payload import Falsification, Replay

    payload = [a for a in attacks if isinstance(a, (Falsification, Replay))]
    channel = [a for a in attacks if isinstance(a, (DenialOfService, Burst, DelayInjection))]
    actuator = [a for a in attacks if isinstance(a, Spoofing)]
    return payload, channel, actuator
