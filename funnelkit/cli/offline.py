"""Offline commands: build, inspect, plot, verify."""
