"""Runs: submission, state machine, stored data and export."""
