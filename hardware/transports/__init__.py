"""Byte transports to a brick: Bluetooth serial, USB, TCP."""
