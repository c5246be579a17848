"""Calling a ROS 2 service so that a reply lost in discovery does not leave the caller waiting for ever.

A DDS service can take a request before its reply writer has matched the client's reply reader; the reply is
then dropped (ros2/rmw_fastrtps#842, "failed to send response (timeout)"), and `service_is_ready()` on the client
side cannot tell. The one remedy open to a caller is to send the request again, so `call_service` is only for
idempotent services: std_srvs/Trigger pause and resume, SetParameters to a fixed value.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

DEFAULT_RESEND = 2.0   # s wall: a request not answered by then is sent again; a live reply takes milliseconds
POLL = 0.05            # s wall, each spin while waiting


class ServiceCallError(RuntimeError):
    """The service did not appear, or answered none of the requests, within the timeout."""


def call_service(client: Any, request: Any, spin: Callable[[float], None], timeout: float,
                 resend: float = DEFAULT_RESEND, clock: Callable[[], float] = time.monotonic) -> Any:
    """Send `request` on the rclpy `client` until one copy is answered and return that response, serving
    callbacks with `spin(seconds)` meanwhile. Raises ServiceCallError after `timeout` s (wall, by `clock`)."""
    deadline = clock() + timeout
    while not client.service_is_ready():
        if clock() > deadline:
            raise ServiceCallError(f"the service {client.srv_name} did not appear in {timeout:g} s")
        spin(POLL)
    futures: list[Any] = []
    last_sent = -float("inf")
    while True:
        for future in futures:
            if future.done():
                return future.result()
        now = clock()
        if now > deadline:
            raise ServiceCallError(f"{client.srv_name} did not answer {len(futures)} request(s) in {timeout:g} s")
        if now >= last_sent + resend:
            futures.append(client.call_async(request))
            last_sent = now
        spin(POLL)
