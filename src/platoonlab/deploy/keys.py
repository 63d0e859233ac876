"""Per-sender keys (`platoonlab deploy --sign`, docs/deploy.md "Attacks"): each vehicle signs
its beacons with its own Ed25519 private key (RFC 8032) and checks every beacon against the
public key of the vehicle it claims to come from.

Why not HMAC keys per sender: a receiver checking an HMAC tag holds the key that makes it,
so a vehicle holding its neighbours' keys could sign in their names; with the run's one key
(`--auth`) any vehicle, or a stolen key, signs for everyone. With signatures a vehicle's
process is given its private key alone and every public key: a stolen vehicle key signs in
that vehicle's name only. The signature is the beacon's 64-byte tag (wire.py, flag bit 1).

Needs the `cryptography` package (the [deploy] extra).
"""

from __future__ import annotations

SIGNATURE_SIZE = 64


def _ed25519():
    try:
        from cryptography.hazmat.primitives.asymmetric import ed25519
        from cryptography.hazmat.primitives import serialization
    except ImportError as exc:  # the launcher refuses --sign before this (InputError)
        raise RuntimeError("per-sender signatures need the cryptography package: pip install "
                           "'platoonlab[deploy]'") from exc
    return ed25519, serialization


def available() -> bool:
    try:
        _ed25519()
        return True
    except RuntimeError:
        return False


def generate(n: int) -> tuple[list[str], dict[str, str]]:
    """n key pairs: (private keys, {index: public key}), raw bytes in hex."""
    ed25519, serialization = _ed25519()
    raw = serialization.Encoding.Raw
    private, public = [], {}
    for i in range(n):
        key = ed25519.Ed25519PrivateKey.generate()
        private.append(key.private_bytes(raw, serialization.PrivateFormat.Raw, serialization.NoEncryption()).hex())
        public[str(i)] = key.public_key().public_bytes(raw, serialization.PublicFormat.Raw).hex()
    return private, public


class SenderKeys:
    """One process's keys: its private key (None: it signs nothing, as the attacker without a
    stolen key) and the public key of every sender it may hear."""

    def __init__(self, private_hex: str | None, public: dict):
        ed25519, _ = _ed25519()
        self._private = None if private_hex is None else ed25519.Ed25519PrivateKey.from_private_bytes(
            bytes.fromhex(private_hex))
        self._public = {int(k): ed25519.Ed25519PublicKey.from_public_bytes(bytes.fromhex(v)) for k, v in public.items()}

    @property
    def can_sign(self) -> bool:
        return self._private is not None

    def sign(self, body: bytes) -> bytes:
        return self._private.sign(body)

    def verify(self, sender: int, body: bytes, signature: bytes) -> bool:
        key = self._public.get(int(sender))
        if key is None or len(signature) != SIGNATURE_SIZE:
            return False
        try:
            key.verify(signature, body)
            return True
        except Exception:  # cryptography's InvalidSignature
            return False
