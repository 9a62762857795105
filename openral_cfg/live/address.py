"""``--foxglove [HOST:]PORT``: parsed without importing the Foxglove SDK (the CLI checks
it before anything is compiled, so a typo is a usage error, exit 2)."""

from __future__ import annotations

import ipaddress
import re

DEFAULT_HOST = "127.0.0.1"  # loopback unless the user names another interface
DEFAULT_PORT = 8765  # Foxglove's default WebSocket port
_LABEL = re.compile(r"(?!-)[A-Za-z0-9-]{1,63}(?<!-)")


class AddressError(ValueError):
    """Not a ``[HOST:]PORT``; the message says what is wrong."""


def parse_address(text: str) -> tuple[str, int]:
    """``8765`` -> (127.0.0.1, 8765); ``HOST:PORT``; ``[IPv6]:PORT``."""
    text = text.strip()
    if not text:
        raise AddressError("empty; give [HOST:]PORT, e.g. 8765 or 127.0.0.1:8765")
    if text.startswith("["):  # [::1]:8765
        host, sep, port_text = text[1:].partition("]:")
        if not sep:
            raise AddressError(f"{text!r}: write an IPv6 address as [ADDR]:PORT")
        try:
            if ipaddress.ip_address(host).version != 6:
                raise ValueError
        except ValueError:
            raise AddressError(f"{host!r} is not an IPv6 address") from None
    elif ":" in text:
        host, _, port_text = text.rpartition(":")
        if ":" in host:
            raise AddressError(f"{text!r}: write an IPv6 address as [ADDR]:PORT")
        if not host:
            raise AddressError(f"{text!r} has no host before ':' (or give PORT alone)")
        _check_host(host)
    else:
        host, port_text = DEFAULT_HOST, text
    return host, _port(port_text)


def _check_host(host: str) -> None:
    try:
        ipaddress.ip_address(host)
        return
    except ValueError:
        pass
    # Dotted quads that ipaddress refused (256.1.1.1, 1.2.3) are typos, not host names.
    if re.fullmatch(r"[0-9.]+", host) or len(host) > 253 or not all(
            _LABEL.fullmatch(label) for label in host.rstrip(".").split(".")):
        raise AddressError(f"{host!r} is neither an IP address nor a host name")


def _port(text: str) -> int:
    if not text.isdigit():
        raise AddressError(f"port {text!r} is not a number")
    port = int(text)
    if not 1 <= port <= 65535:
        raise AddressError(f"port {port} is outside 1-65535")
    return port


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def url(host: str, port: int) -> str:
    """The address to type into Foxglove's "Open connection" dialog."""
    shown = f"[{host}]" if ":" in host else host
    return f"ws://{shown}:{port}"
