"""The on-brick runner: NXC source (runner.nxc), its mailbox protocol (PROTOCOL.md).

PC side: protocol.py (constants, spec encoding), replies.py (decoding), build.py (nbc).
"""
