"""The one request rlc makes of a Franka controller by itself: the robot's URDF.

libfranka (protocol version 10) builds its dynamics model client-side from a URDF the robot serves, but its
Python bindings do not hand that URDF out. The request is small: over the command TCP connection (port 1337),
``Connect`` (command 0, payload ``<HH>`` protocol version and UDP port; reply ``<BH>`` status and version), then
``GetRobotModel`` (command 11, no payload; reply ``<B>`` status followed by the URDF in UTF-8). Every message starts
with the header ``<III>``: command, command id, total size including the 12-byte header. A connected robot streams
its state by UDP to the port named in ``Connect``: the request binds one for as long as it is connected (a port of
0 makes the simulated robot fail every send until it is restarted).
"""

from __future__ import annotations

import socket
import struct

from rlc.errors import RLCError

PORT = 1337
"""The Franka controller's command port (libfranka dials no other)."""
PROTOCOL_VERSION = 10
CONNECT, GET_ROBOT_MODEL = 0, 11
_HEADER = struct.Struct("<III")
_STATUS_NAMES = {0: "success", 1: "incompatible library version"}


class RobotProtocolError(RLCError, ConnectionError):
    """The robot did not answer as a Franka controller of protocol version 10 does."""


def _receive(stream: socket.socket, size: int) -> bytes:
    data = bytearray()
    while len(data) < size:
        chunk = stream.recv(size - len(data))
        if not chunk:
            raise RobotProtocolError(f"the robot closed the connection after {len(data)} of {size} bytes")
        data.extend(chunk)
    return bytes(data)


def _request(stream: socket.socket, command: int, command_id: int, payload: bytes = b"") -> bytes:
    stream.sendall(_HEADER.pack(command, command_id, _HEADER.size + len(payload)) + payload)
    answer, answer_id, size = _HEADER.unpack(_receive(stream, _HEADER.size))
    if answer != command or answer_id != command_id or size < _HEADER.size:
        raise RobotProtocolError(f"unexpected reply (command {answer}, id {answer_id}, size {size}) to command "
                                 f"{command} id {command_id}")
    return _receive(stream, size - _HEADER.size)


def fetch_urdf(host: str, *, port: int = PORT, timeout: float = 5.0) -> str:
    """The URDF the Franka controller at ``host`` serves (the model libfranka itself builds on).

    Parameters
    ----------
    host : str
        The robot's address (e.g. ``172.16.0.2``, or ``127.0.0.1`` for the simulated robot).
    port : int
        Its command port.
    timeout : float
        Seconds to wait for the connection and each reply.

    Raises
    ------
    RobotProtocolError
        No robot at ``host``, another protocol version, or a malformed reply.
    """
    try:
        with socket.create_connection((host, port), timeout=timeout) as stream, \
                socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as states:
            states.bind((stream.getsockname()[0], 0))     # the robot streams its state here while we are connected
            reply = _request(stream, CONNECT, 1, struct.pack("<HH", PROTOCOL_VERSION, states.getsockname()[1]))
            if len(reply) < 3:
                raise RobotProtocolError(f"short Connect reply ({len(reply)} bytes)")
            status, version = struct.unpack("<BH", reply[:3])
            if status != 0:
                raise RobotProtocolError(f"the robot refused the connection: {_STATUS_NAMES.get(status, status)} "
                                         f"(robot protocol {version}, rlc speaks {PROTOCOL_VERSION})")
            reply = _request(stream, GET_ROBOT_MODEL, 2)
    except OSError as error:
        raise RobotProtocolError(f"cannot reach a Franka controller at {host}:{port}: {error}") from error
    if not reply or reply[0] != 0:
        raise RobotProtocolError(f"the robot did not serve its model (status {reply[:1].hex() or 'none'})")
    text = reply[1:].decode("utf-8", errors="strict")
    if "<robot" not in text:
        raise RobotProtocolError("the robot's model is not a URDF")
    return text
