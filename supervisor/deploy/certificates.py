"""A throwaway certificate authority for trials and tests, through the `openssl` command.

    python -m supervisor.deploy.certificates DIR router supervisor-sup-1 drone-d1 ...

writes `DIR/ca.pem` (+ `ca.key`) and, per name, `DIR/<name>.pem` and `DIR/<name>.key`: P-256
keys, the name as the certificate's common name (what `fleetsafe acl --auth tls` matches), and
`localhost`/`127.0.0.1` plus any `--host` as subject alternative names (what a client checks on
the router's certificate). Private keys are mode 600. A production fleet should use its own PKI;
this is for bringing a test bench up.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

CURVE = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]


@dataclass(frozen=True)
class Issued:
    certificate: Path
    private_key: Path


def openssl() -> str:
    path = shutil.which("openssl")
    if path is None:
        raise RuntimeError("the openssl command is not installed")
    return path


def _run(args: Sequence[str]) -> None:
    done = subprocess.run([openssl(), *args], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"openssl {args[0]} failed: {done.stderr.strip()[-300:]}")


def make_ca(directory: Path, name: str = "fleetsafe-ca", days: int = 30) -> Issued:
    directory.mkdir(parents=True, exist_ok=True)
    ca = Issued(directory / "ca.pem", directory / "ca.key")
    _run(
        [
            "req",
            "-x509",
            *CURVE,
            "-keyout",
            str(ca.private_key),
            "-out",
            str(ca.certificate),
            "-days",
            str(days),
            "-subj",
            f"/CN={name}",
        ]
    )
    os.chmod(ca.private_key, 0o600)
    return ca


def issue(ca: Issued, name: str, hosts: Sequence[str] = (), days: int = 30) -> Issued:
    """A certificate for `name` (common name), signed by `ca`, usable by servers and clients."""
    directory = ca.certificate.parent
    out = Issued(directory / f"{name}.pem", directory / f"{name}.key")
    csr = directory / f"{name}.csr"
    ext = directory / f"{name}.ext"
    sans = ["DNS:localhost", "IP:127.0.0.1"] + [
        f"IP:{h}" if h.replace(".", "").isdigit() else f"DNS:{h}" for h in hosts
    ]
    ext.write_text(
        f"subjectAltName={','.join(sans)}\nbasicConstraints=CA:FALSE\n"
        "extendedKeyUsage=serverAuth,clientAuth\n",
        "utf-8",
    )
    _run(["req", *CURVE, "-keyout", str(out.private_key), "-out", str(csr), "-subj", f"/CN={name}"])
    _run(
        [
            "x509",
            "-req",
            "-in",
            str(csr),
            "-CA",
            str(ca.certificate),
            "-CAkey",
            str(ca.private_key),
            "-CAcreateserial",
            "-out",
            str(out.certificate),
            "-days",
            str(days),
            "-extfile",
            str(ext),
        ]
    )
    os.chmod(out.private_key, 0o600)
    csr.unlink()
    ext.unlink()
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m supervisor.deploy.certificates")
    parser.add_argument("directory", type=Path)
    parser.add_argument("names", nargs="+", help="common names, e.g. router drone-d1")
    parser.add_argument("--host", action="append", default=[], help="extra SAN (router host)")
    parser.add_argument("--days", type=int, default=30)
    args = parser.parse_args(argv)
    try:
        ca = make_ca(args.directory, days=args.days)
        for name in args.names:
            issue(ca, name, args.host, args.days)
    except RuntimeError as exc:
        print(exc, file=sys.stderr)
        return 2
    print(f"wrote {ca.certificate} and {len(args.names)} certificates in {args.directory}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
