"""Realtime: the agent endpoint, the viewer hub and websocket fan-out."""
