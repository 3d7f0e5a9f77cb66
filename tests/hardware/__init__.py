"""Tests of the hardware library: runtime, simulator, device and agent."""
