"""nxtlab hardware library: controller runtime, simulators, NXT drivers and the station agent.

This package has no web or database dependencies; the server (``app``) imports it, never the
reverse.
"""
