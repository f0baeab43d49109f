#!/usr/bin/env python3
"""The simulated Franka arm (franka-sim: libfranka protocol 10, MuJoCo) on 127.0.0.1:1337, in the foreground.

Serves the arm-only FR3 model written by ``prepare_model.py`` (no network), no gripper, with the robot's motion
limits enforced (a torque rising faster than 1000 N·m/s or beyond 87/12 N·m aborts the motion with a reflex).
Gravity is compensated by the simulated robot, as by the real one. Stops on Ctrl-C or SIGTERM, and by itself after
``--max-seconds``.

Runs in the simulator's own environment (``make franka-sim``); uses nothing of rlc.

    python serve.py --model DIR/fr3_arm.xml [--max-seconds S] [--comm-constraints] [--no-motion-limits]
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, required=True, help="the arm-only MJCF (prepare_model.py)")
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (loopback by default)")
    parser.add_argument("--port", type=int, default=1337, help="libfranka dials 1337 only")
    parser.add_argument("--max-seconds", type=float, default=3600.0, help="stop by itself after this long")
    parser.add_argument("--comm-constraints", action="store_true", help="abort after 20 lost command cycles")
    parser.add_argument("--no-motion-limits", action="store_true", help="log limit violations, do not abort")
    args = parser.parse_args()
    model = args.model.resolve()
    if not model.is_file():
        sys.exit(f"no model at {model}: run prepare_model.py (make franka-sim does)")
    os.environ["FR3_MJCF"] = str(model)      # read when the simulation is built: no download

    from franka_sim import FrankaSimServer

    server = FrankaSimServer(host=args.host, port=args.port, enable_gripper=False,
                             enforce_motion_limits=not args.no_motion_limits,
                             enforce_comm_constraints=args.comm_constraints)

    def interrupt(number, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)
    lifetime = threading.Timer(args.max_seconds, lambda: os.kill(os.getpid(), signal.SIGINT))
    lifetime.daemon = True
    lifetime.start()
    print(f"serving the simulated FR3 on {args.host}:{args.port} for at most {args.max_seconds:g} s "
          "(Ctrl-C stops it)", flush=True)
    try:
        server.start()                       # binds, builds the physics, runs it in this thread
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)   # a second signal must not break the teardown
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        lifetime.cancel()
        watchdog = threading.Timer(15.0, lambda: os._exit(130))
        watchdog.daemon = True
        watchdog.start()
        server.stop()
        watchdog.cancel()
        print("stopped", flush=True)


if __name__ == "__main__":
    main()
