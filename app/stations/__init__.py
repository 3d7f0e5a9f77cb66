"""Experiment stations: registration, tokens and derived status."""
