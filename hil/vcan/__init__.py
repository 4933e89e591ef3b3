"""Run a command with a real SocketCAN ``vcan0``: ``python -m hil.vcan [--] CMD...``.

Directly on the host when its kernel can create vcan; otherwise inside a throwaway QEMU (TCG)
VM booting Debian's generic kernel with a busybox initramfs that shares the host ``/``
read-only, so CMD sees the same files, Python and venv as the caller. See docs/socketcan.md.
"""

from .provision import Unavailable
from .runner import EXIT_RUNNER, EXIT_SKIPPED, EXIT_TIMEOUT, run

__all__ = ["run", "Unavailable", "EXIT_SKIPPED", "EXIT_TIMEOUT", "EXIT_RUNNER"]
