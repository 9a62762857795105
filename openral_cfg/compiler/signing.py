"""ed25519 plan signatures: for a plan that must run where its robot description is not.

A plan hash proves nothing about who wrote a plan (anyone can recompute a sha256), so a
plan that the runtime cannot re-derive from its description needs a signature by a key
the operator trusts. What is signed is ``plan.signed_bytes``: the canonical JSON of the
whole plan but its ``signature`` field (plan_hash included). The signature is stored in
the plan (``RuntimePlan.signature``) and is outside the plan hash, so signing changes
neither ``plan_hash`` nor a launch file's ``--plan-hash``.

Keys are PEM files (PKCS#8 private key, SubjectPublicKeyInfo public key), the format
OpenSSL and ``ssh-keygen -e -m PKCS8`` read. ``cryptography`` (PyCA) does the maths.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import os
from pathlib import Path

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

from openral_cfg.compiler.plan import PlanSignature, RuntimePlan, signed_bytes
from openral_cfg.diagnostics import Diagnostic, diag

PRIVATE_KEY_FILE = "openral-plan.key"
PUBLIC_KEY_FILE = "openral-plan.pub"
MAX_KEY_BYTES = 64 * 1024


def key_id(public_key: Ed25519PublicKey) -> str:
    raw = public_key.public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)
    return hashlib.sha256(raw).hexdigest()


def sign_plan(plan: RuntimePlan, private_key: Ed25519PrivateKey) -> RuntimePlan:
    """The plan with its signature (any earlier signature replaced)."""
    unsigned = plan.model_copy(update={"signature": None})
    value = private_key.sign(signed_bytes(unsigned))
    return plan.model_copy(update={"signature": PlanSignature(
        key_id=key_id(private_key.public_key()), value=base64.b64encode(value).decode("ascii"))})


def signature_problem(plan: RuntimePlan, public_key: Ed25519PublicKey,
                      shown: str) -> Diagnostic | None:
    """OR533 for an unsigned plan, OR534 for one not signed by ``public_key`` (another key,
    or content changed after signing); None when the signature holds."""
    sig = plan.signature
    if sig is None:
        return diag("OR533", "the plan is not signed, and --require-signature asks for a plan "
                    "signed by the given key", path=shown,
                    hint="sign it where it is compiled: `openral plan ... --format json "
                    "--sign KEYFILE`")
    expected = key_id(public_key)
    if sig.key_id != expected:
        return diag("OR534", f"the plan is signed by key {sig.key_id[:16]}..., not by the "
                    f"required key {expected[:16]}...", path=shown,
                    hint="sign the plan with the private key of the --require-signature "
                    "public key")
    try:
        value = base64.b64decode(sig.value, validate=True)
        public_key.verify(value, signed_bytes(plan))
    except (InvalidSignature, binascii.Error, ValueError):
        return diag("OR534", "the plan's signature does not verify: the plan was changed "
                    "after it was signed", path=shown,
                    hint="recompile and sign it again with `openral plan --sign KEYFILE`")
    return None


def _read_key_file(path: Path) -> bytes | Diagnostic:
    try:
        if not path.is_file():
            return diag("OR535", "no such key file", path=str(path),
                        hint="`openral keys generate DIR` writes a key pair")
        if path.stat().st_size > MAX_KEY_BYTES:
            return diag("OR535", "the key file is too large to be a key", path=str(path))
        return path.read_bytes()
    except OSError as exc:
        return diag("OR535", f"cannot read the key file: {exc}", path=str(path))


def load_private_key(path: Path) -> Ed25519PrivateKey | Diagnostic:
    data = _read_key_file(path)
    if isinstance(data, Diagnostic):
        return data
    try:
        key = serialization.load_pem_private_key(data, password=None)
    except (ValueError, TypeError) as exc:
        return diag("OR535", f"not an unencrypted PEM private key: {exc}", path=str(path),
                    hint=f"pass the private key ({PRIVATE_KEY_FILE}) that `openral keys "
                    "generate` wrote")
    if not isinstance(key, Ed25519PrivateKey):
        return diag("OR535", f"a {type(key).__name__}, not an ed25519 private key",
                    path=str(path))
    return key


def load_public_key(path: Path) -> Ed25519PublicKey | Diagnostic:
    data = _read_key_file(path)
    if isinstance(data, Diagnostic):
        return data
    try:
        key = serialization.load_pem_public_key(data)
    except (ValueError, TypeError) as exc:
        return diag("OR535", f"not a PEM public key: {exc}", path=str(path),
                    hint=f"pass the public key ({PUBLIC_KEY_FILE}) that `openral keys "
                    "generate` wrote")
    if not isinstance(key, Ed25519PublicKey):
        return diag("OR535", f"a {type(key).__name__}, not an ed25519 public key",
                    path=str(path))
    return key


def generate_keys(folder: Path) -> tuple[Path, Path]:
    """Write a new key pair into ``folder``: the private key created with mode 0600
    (O_EXCL: never over an existing file, never readable by others even for an instant),
    the public key 0644. FileExistsError if either file exists; nothing is written then."""
    private_path, public_path = folder / PRIVATE_KEY_FILE, folder / PUBLIC_KEY_FILE
    existing = [p for p in (private_path, public_path) if p.exists() or p.is_symlink()]
    if existing:
        raise FileExistsError(", ".join(str(p) for p in existing))
    key = Ed25519PrivateKey.generate()
    private_pem = key.private_bytes(serialization.Encoding.PEM,
                                    serialization.PrivateFormat.PKCS8,
                                    serialization.NoEncryption())
    public_pem = key.public_key().public_bytes(serialization.Encoding.PEM,
                                               serialization.PublicFormat.SubjectPublicKeyInfo)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    fd = os.open(private_path, flags, 0o600)
    try:
        os.fchmod(fd, 0o600)  # whatever the umask said
        os.write(fd, private_pem)
    finally:
        os.close(fd)
    try:
        fd = os.open(public_path, flags, 0o644)
        try:
            os.write(fd, public_pem)
        finally:
            os.close(fd)
    except OSError:
        private_path.unlink(missing_ok=True)  # no half pair left behind
        raise
    return private_path, public_path
