"""Hardware-in-the-loop for the ``kinova_gen3`` target: frame codec, SLCAN bus, bridge and mock.

Chain: C robif (``targets/kinova_gen3``) ⇄ CAN FD frames (SLCAN over a pty or serial device,
or SocketCAN) ⇄ :mod:`exsce.hil.bridge` (python-can) ⇄ zenoh on 127.0.0.1 (no multicast) ⇄
:mod:`exsce.hil.mock` (a lock-step simulated Gen3). The frame layout is documented in
``targets/kinova_gen3/README.md`` and implemented in :mod:`exsce.hil.wire`.
"""

from exsce.hil.wire import Command, ConfigFrame, Feedback

__all__ = ["Command", "ConfigFrame", "Feedback"]
