"""Baseline policies for octobench, written against octobench's public API only."""
