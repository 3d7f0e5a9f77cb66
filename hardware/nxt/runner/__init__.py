"""The on-brick runner: NXC source (runner.nxc), its mailbox protocol (PROTOCOL.md, protocol.py)."""
