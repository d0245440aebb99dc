"""Replay recorded laser data through the coordinators."""
