"""Dispatch of queued runs to idle stations."""
