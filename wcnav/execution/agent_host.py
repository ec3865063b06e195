"""The child process of :class:`wcnav.execution.isolation.AgentProcess`: ``python -m
wcnav.execution.agent_host FD`` serves one agent over the socket ``FD``.

Messages (pickled tuples): ``("build", spec, seed, sys_path)`` -> the agent's attachments;
``("reset",)``; ``("step", timestep)`` -> ``(action, telemetry)``. Each answer is ``("ok",
value)``, ``("bad-input", message)`` (the factory rejected its parameters: exit 2 in the parent)
or ``("fault", what, text)`` (the agent raised, or gave what cannot be sent). The parent checks
what comes back (:mod:`wcnav.agent.fault`); the child exits when its socket closes.
"""
from __future__ import annotations

import signal
import sys
from multiprocessing.connection import Connection
from typing import Any

from wcnav.agent import registry
from wcnav.agent.fault import AgentFault
from wcnav.agent.protocol import NO_TELEMETRY
from wcnav.config import ConfigError


def _raised(e: BaseException) -> str:
    if isinstance(e, SystemExit):
        return f"raised SystemExit({e.code!r})"
    return f"raised {type(e).__name__}: {e}"


def serve(conn: Connection) -> None:
    agent: Any = None
    conn.send(("ok", None))                              # ready: wcnav is imported
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        op = message[0]
        what = {"build": "its import and factory", "reset": "reset()", "step": "__call__"}.get(op, op)
        try:
            if op == "build":
                _, spec, seed, path = message
                sys.path[:] = path
                agent = registry.build(spec, seed)
                get = getattr(agent, "attachments", None)
                what = "attachments()"
                value = get() if get is not None else {}
            elif op == "reset":
                agent.reset()
                value = None
            elif op == "step":
                action = agent(message[1])
                get = getattr(agent, "telemetry", None)
                what = "telemetry()"
                value = (action, NO_TELEMETRY if get is None else get())
            else:
                value = None
        except ConfigError as e:
            conn.send(("bad-input", str(e)))
            continue
        except KeyboardInterrupt:
            return
        except AgentFault as f:
            conn.send(("fault", f.field, f.value))
            continue
        except BaseException as e:  # noqa: BLE001 - the agent's: reported, then the child ends
            conn.send(("fault", what, _raised(e)))
            return
        try:
            conn.send(("ok", value))
        except Exception as e:  # noqa: BLE001 - e.g. an unpicklable telemetry
            conn.send(("fault", what, f"returned what cannot be sent to wcnav ({type(e).__name__}: {e})"))
            return


def main() -> None:
    # Ctrl-C reaches the whole process group: the run's process decides (it ends the run, closes
    # its log and this socket). A host that died of it first made the run's own interrupt an
    # agent crash (exit 1, not 130) whenever the run saw the dead socket before its KeyboardInterrupt.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    conn = Connection(int(sys.argv[1]))
    try:
        serve(conn)
    finally:
        conn.close()


if __name__ == "__main__":
    main()
