"""Tests of the NXT driver: LCP codec, Brick, transports."""
