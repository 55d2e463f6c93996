"""Mutual TLS for the MCC link: a small private CA, the robot's certificate, MCC certificates.

Key folder (`altar keys init DIR`):

    ca.crt  ca.key            the CA: signs the robot and every MCC (keep ca.key off the robot)
    robot.crt  robot.key      the robot's certificate (CN/SAN altar-robot, localhost, 127.0.0.1)
    clients/NAME.crt  .key    one client certificate per MCC (CN = NAME)

The robot needs ca.crt, robot.crt and robot.key; an MCC needs ca.crt and its own clients/NAME.*.
Private keys are written with mode 0600. Keys are ECDSA P-256: small certificates, fast handshakes.

The robot requires a client certificate signed by its CA (the handshake fails otherwise, so a
client without one can neither read nor command); an optional allowlist of client names (the
certificate's CN) narrows that to chosen MCCs. TLS 1.2 is the floor.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import re
import ssl
from pathlib import Path
from typing import Any

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

#: The robot certificate's name; an MCC checks it (`server_hostname`) whatever address it dials.
ROBOT_HOSTNAME = "altar-robot"
DEFAULT_CLIENT = "mcc"

CA_CERT, CA_KEY = "ca.crt", "ca.key"
ROBOT_CERT, ROBOT_KEY = "robot.crt", "robot.key"
CLIENTS_DIR = "clients"

CA_DAYS = 10 * 365
LEAF_DAYS = 5 * 365
# Backdated so a robot whose clock is a little behind (no RTC before the first GPS fix) still
# accepts a freshly made certificate.
_BACKDATE = dt.timedelta(days=1)

_NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


class TlsError(Exception):
    """A key folder that is missing, incomplete or would be overwritten (the message names it)."""


# --------------------------------------------------------------------------- key folder


def init_keys(dir: Path) -> None:
    """Create a CA, the robot certificate and the client `mcc` in `dir` (created if missing).

    Refuses (FileExistsError) if `dir` already holds a CA: a new CA would lock out every MCC.
    """
    dir = Path(dir)
    for name in (CA_CERT, CA_KEY):
        if (dir / name).exists():
            raise FileExistsError(f"{dir / name} already exists: refusing to overwrite the CA")
    targets = [dir / ROBOT_CERT, dir / ROBOT_KEY, *client_paths(dir, DEFAULT_CLIENT)]
    for path in targets:
        if path.exists():
            raise FileExistsError(f"{path} already exists: refusing to overwrite it")
    dir.mkdir(parents=True, exist_ok=True)
    (dir / CLIENTS_DIR).mkdir(exist_ok=True)
    now = _now()

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name(
        [
            x509.NameAttribute(NameOID.COMMON_NAME, "ALTAR CA"),
            x509.NameAttribute(NameOID.ORGANIZATION_NAME, "ALTAR"),
        ]
    )
    ca_cert = (
        x509.CertificateBuilder()
        .subject_name(ca_name)
        .issuer_name(ca_name)
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - _BACKDATE)
        .not_valid_after(now + dt.timedelta(days=CA_DAYS))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(_key_usage(cert_sign=True), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()), False)
        .sign(ca_key, hashes.SHA256())
    )
    _write_key(dir / CA_KEY, ca_key)
    _write_cert(dir / CA_CERT, ca_cert)

    san = x509.SubjectAlternativeName(
        [
            x509.DNSName(ROBOT_HOSTNAME),
            x509.DNSName("localhost"),
            x509.IPAddress(ipaddress.ip_address("127.0.0.1")),
            x509.IPAddress(ipaddress.ip_address("::1")),
        ]
    )
    key, cert = _issue(ca_key, ca_cert, ROBOT_HOSTNAME, ExtendedKeyUsageOID.SERVER_AUTH, san)
    _write_key(dir / ROBOT_KEY, key)
    _write_cert(dir / ROBOT_CERT, cert)
    add_mcc(dir, DEFAULT_CLIENT)


def add_mcc(dir: Path, name: str) -> Path:
    """Issue a client certificate `name` (its CN) signed by the CA in `dir`; return the .crt path.

    The name must be 1–64 letters, digits, `_`, `.` or `-`; an existing client is not replaced.
    """
    dir = Path(dir)
    if not _NAME_RE.fullmatch(name):
        raise ValueError(f"client name {name!r}: use 1–64 letters, digits, '_', '.' or '-'")
    crt, key_path = client_paths(dir, name)
    if crt.exists() or key_path.exists():
        raise FileExistsError(f"{crt} already exists: client {name!r} is issued")
    ca_key, ca_cert = _load_ca(dir)
    key, cert = _issue(ca_key, ca_cert, name, ExtendedKeyUsageOID.CLIENT_AUTH, None)
    crt.parent.mkdir(exist_ok=True)
    _write_key(key_path, key)
    _write_cert(crt, cert)
    return crt


def client_paths(dir: Path, name: str) -> tuple[Path, Path]:
    """(certificate, key) paths of client `name` in the key folder `dir`."""
    base = Path(dir) / CLIENTS_DIR
    return base / f"{name}.crt", base / f"{name}.key"


# --------------------------------------------------------------------------- SSL contexts


class _ServerContext(ssl.SSLContext):
    """An SSLContext that also carries the client-name allowlist, so MccServer can apply it."""

    allowed_clients: frozenset[str] | None = None


def server_context(dir: Path, allowed_clients: frozenset[str] | None = None) -> ssl.SSLContext:
    """The robot's context: its certificate, a client certificate signed by the CA required.

    `allowed_clients` (certificate CNs) is carried on the context; `MccServer(ssl=...)` closes a
    connection whose client is not in it (`check_allowed`). None allows every client of the CA.
    """
    dir = Path(dir)
    ca, crt, key = dir / CA_CERT, dir / ROBOT_CERT, dir / ROBOT_KEY
    _require(ca, crt, key)
    ctx = _ServerContext(ssl.PROTOCOL_TLS_SERVER)
    ctx.minimum_version = ssl.TLSVersion.TLSv1_2
    ctx.verify_mode = ssl.CERT_REQUIRED
    ctx.load_cert_chain(crt, key)
    ctx.load_verify_locations(cafile=ca)
    if allowed_clients is not None:
        bad = [n for n in allowed_clients if not isinstance(n, str) or not n]
        if bad:
            raise ValueError(f"allowed_clients holds invalid names {bad!r}")
        ctx.allowed_clients = frozenset(allowed_clients)
    return ctx


def client_context(dir: Path, name: str = DEFAULT_CLIENT) -> ssl.SSLContext:
    """An MCC's context: trusts only the CA in `dir`, presents clients/NAME.crt.

    Connect with `server_hostname=ROBOT_HOSTNAME` (the robot's certificate name) when dialling
    the robot by an address its certificate does not list.
    """
    dir = Path(dir)
    ca = dir / CA_CERT
    crt, key = client_paths(dir, name)
    _require(ca, crt, key)
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)  # check_hostname and CERT_REQUIRED by default
    ctx.minimum_version = ssl.TLSVersion.TLSv1_2
    ctx.load_verify_locations(cafile=ca)
    ctx.load_cert_chain(crt, key)
    return ctx


def allowed_clients_of(ctx: ssl.SSLContext | None) -> frozenset[str] | None:
    """The allowlist `server_context` attached to `ctx`, None for none."""
    return getattr(ctx, "allowed_clients", None)


def peer_name(ssl_object: Any) -> str | None:
    """The CN of the verified peer certificate of an `ssl.SSLObject`/`SSLSocket`, None if none."""
    if ssl_object is None:
        return None
    cert = ssl_object.getpeercert()
    if not cert:
        return None
    for rdn in cert.get("subject", ()):
        for key, value in rdn:
            if key == "commonName":
                return str(value)
    return None


def peer_subject(ssl_object: Any) -> str:
    """The verified peer certificate's subject as `CN=…, O=…` (for logs), "?" if none."""
    cert = ssl_object.getpeercert() if ssl_object is not None else None
    if not cert:
        return "?"
    short = {"commonName": "CN", "organizationName": "O", "organizationalUnitName": "OU"}
    return ", ".join(
        f"{short.get(key, key)}={value}" for rdn in cert.get("subject", ()) for key, value in rdn
    )


def check_allowed(ssl_object: Any, allowed: frozenset[str] | None) -> bool:
    """True if the verified client of `ssl_object` may talk to the robot.

    `allowed` None: every client with a certificate of the CA (the handshake checked it);
    otherwise only clients whose certificate CN is in `allowed`.
    """
    if allowed is None:
        return True
    name = peer_name(ssl_object)
    return name is not None and name in allowed


# --------------------------------------------------------------------------- listening policy


def is_loopback(host: str) -> bool:
    """True for `localhost` and loopback addresses (127.0.0.0/8, ::1); False for anything else."""
    h = host.strip().strip("[]")
    if h.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False  # a host name may resolve anywhere


def require_tls_for(host: str, tls_dir: Path | str | None, insecure: bool) -> None:
    """Refuse (ValueError) to listen on a non-loopback `host` without TLS, unless `insecure`."""
    if tls_dir is not None or insecure or is_loopback(host):
        return
    raise ValueError(
        f"refusing to listen on {host!r} without TLS: anyone who can reach that address could "
        "read the robot and command it. Give --tls DIR (keys from `altar keys init DIR`), "
        "listen on 127.0.0.1, or pass --insecure to accept the risk."
    )


# --------------------------------------------------------------------------- internals


def _now() -> dt.datetime:
    return dt.datetime.now(dt.UTC).replace(microsecond=0)


def _key_usage(*, cert_sign: bool) -> x509.KeyUsage:
    return x509.KeyUsage(
        digital_signature=not cert_sign,
        content_commitment=False,
        key_encipherment=False,
        data_encipherment=False,
        key_agreement=False,
        key_cert_sign=cert_sign,
        crl_sign=cert_sign,
        encipher_only=False,
        decipher_only=False,
    )


def _issue(
    ca_key: ec.EllipticCurvePrivateKey,
    ca_cert: x509.Certificate,
    common_name: str,
    usage: x509.ObjectIdentifier,
    san: x509.SubjectAlternativeName | None,
) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    key = ec.generate_private_key(ec.SECP256R1())
    now = _now()
    builder = (
        x509.CertificateBuilder()
        .subject_name(
            x509.Name(
                [
                    x509.NameAttribute(NameOID.COMMON_NAME, common_name),
                    x509.NameAttribute(NameOID.ORGANIZATION_NAME, "ALTAR"),
                ]
            )
        )
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - _BACKDATE)
        .not_valid_after(now + dt.timedelta(days=LEAF_DAYS))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(_key_usage(cert_sign=False), critical=True)
        .add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), False
        )
    )
    if san is not None:
        builder = builder.add_extension(san, critical=False)
    return key, builder.sign(ca_key, hashes.SHA256())


def _load_ca(dir: Path) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    crt, key_path = dir / CA_CERT, dir / CA_KEY
    _require(crt, key_path)
    cert = x509.load_pem_x509_certificate(crt.read_bytes())
    key = serialization.load_pem_private_key(key_path.read_bytes(), password=None)
    if not isinstance(key, ec.EllipticCurvePrivateKey):
        raise TlsError(f"{key_path} is not an EC private key made by `altar keys init`")
    return key, cert


def _require(*paths: Path) -> None:
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        raise TlsError(f"missing key file(s) {', '.join(missing)} (run `altar keys init DIR`)")


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    data = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    # O_EXCL: never overwrite a key; 0600 from creation, so the key is never readable by others.
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        os.fchmod(fd, 0o600)
        os.write(fd, data)
    finally:
        os.close(fd)


def _write_cert(path: Path, cert: x509.Certificate) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        os.write(fd, cert.public_bytes(serialization.Encoding.PEM))
    finally:
        os.close(fd)
