"""Which requests the server admits, checked before any route runs (an ASGI middleware).

- **Host** (DNS rebinding: a page of another site whose name was pointed at 127.0.0.1 would
  otherwise read every answer): the Host header's name must be the address served, or one of
  the loopback names when that is a loopback address; else 421 Misdirected Request. Served
  on every interface (0.0.0.0, ::), IP literals and this machine's name are accepted, never
  another domain's name.
- **Origin** (cross-site requests: a form on another site posting to the API): a
  state-changing request (POST, PUT, PATCH, DELETE) whose Origin names another host is
  refused with 403.
- **Token**: a state-changing request must carry the per-session token in the
  ``x-faceset-token`` header (403 otherwise). The page reads it from ``GET /api/info``, which
  another site's page cannot read (no CORS headers are ever sent), and a custom header makes
  the browser ask first (a CORS preflight, which is refused).
- **Body size**: every request body is bounded by its route's limit (``body_limit``): a
  ``Content-Length`` above it is refused with 413 without keeping any of the body (read and
  dropped up to ``DRAIN_LIMIT``, so that the client sees the answer; beyond, the connection
  is closed), and a body sent in chunks is cut off at the limit.

Every refusal is ``{"error": "one line"}``.
"""

from __future__ import annotations

import ipaddress
import secrets
import socket

from starlette.exceptions import HTTPException
from starlette.responses import JSONResponse

STATE_CHANGING = frozenset({"POST", "PUT", "PATCH", "DELETE"})
TOKEN_HEADER = "x-faceset-token"
LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})
ALL_INTERFACES = frozenset({"0.0.0.0", "::", ""})
MB = 2**20
DRAIN_LIMIT = 64 * MB  # a refused body up to this size is read (and dropped) before the answer


def new_token() -> str:
    return secrets.token_hex(16)


def host_name(value: str) -> str:
    """The name part of a Host header or of an Origin's authority: lower case, no port, no
    brackets around an IPv6 literal."""
    value = value.strip().lower()
    if value.startswith("["):
        return value[1 : value.find("]")] if "]" in value else value
    return value.rsplit(":", 1)[0] if value.count(":") == 1 else value


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


class HostPolicy:
    """The host names a server bound to ``address`` answers to."""

    def __init__(self, address: str):
        address = host_name(address)
        self.any_ip = address in ALL_INTERFACES
        names = {address}
        if address in LOOPBACK_NAMES or (
            _is_ip(address) and ipaddress.ip_address(address).is_loopback
        ):
            names |= LOOPBACK_NAMES
        if self.any_ip:
            names |= LOOPBACK_NAMES | {socket.gethostname().lower()}
        self.names = frozenset(names)

    def allows(self, name: str) -> bool:
        return name in self.names or (self.any_ip and _is_ip(name))


class BodyTooLarge(HTTPException):
    """A body sent in chunks grew past its route's limit (an HTTPException, so that FastAPI's
    body parsing passes it on as it is)."""

    def __init__(self, limit: int):
        super().__init__(413, _too_large_message(limit))


class Guard:
    """The ASGI middleware: Host, Origin, token and body size, as the module says."""

    def __init__(self, app, policy: HostPolicy, token: str, body_limit):
        self.app = app
        self.policy = policy
        self.token = token
        self.body_limit = body_limit  # (method, path) -> bytes

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        method = scope["method"].upper()
        refusal = self._refusal(headers, method)
        if refusal is not None:
            status, message = refusal
            return await JSONResponse({"error": message}, status_code=status)(scope, receive, send)
        limit = self.body_limit(method, scope["path"])
        declared = headers.get("content-length", "")
        if declared.isdigit() and int(declared) > limit:
            if int(declared) <= DRAIN_LIMIT:  # read and drop it, so the client sees the 413
                await _drain(receive)
            return await _too_large(limit)(scope, receive, send)
        seen = 0

        async def bounded_receive():
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    raise BodyTooLarge(limit)
            return message

        started = False

        async def tracking_send(message):
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, bounded_receive, tracking_send)
        except BodyTooLarge:
            if not started:
                await _too_large(limit)(scope, receive, send)

    def _refusal(self, headers: dict, method: str) -> tuple[int, str] | None:
        host = host_name(headers.get("host", ""))
        if not self.policy.allows(host):
            return 421, "this server does not answer to that host name"
        if method not in STATE_CHANGING:
            return None
        origin = headers.get("origin")
        if origin is not None:
            authority = origin.split("://", 1)[1] if "://" in origin else ""
            if origin == "null" or host_name(authority) != host:
                return 403, "cross-site request refused: the Origin is not this page"
        if not secrets.compare_digest(headers.get(TOKEN_HEADER, ""), self.token):
            return 403, "missing or wrong session token: reload the page"
        return None


async def _drain(receive) -> None:
    """Read a request's body to its end, keeping none of it."""
    while True:
        message = await receive()
        if message["type"] != "http.request" or not message.get("more_body", False):
            return


def _too_large_message(limit: int) -> str:
    if limit == 0:
        return "this route takes no request body"
    size = f"{limit // MB} MB" if limit >= MB else f"{limit // 1024} KB"
    return f"the request body is larger than {size}"


def _too_large(limit: int) -> JSONResponse:
    return JSONResponse({"error": _too_large_message(limit)}, status_code=413)
