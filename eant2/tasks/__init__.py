"""Benchmarks: batch-evaluated control tasks implementing ``eant2.protocol.Task``."""
