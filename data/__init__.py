"""Shipped data (cycles, component maps, real-road logs, the paper's tables); see the README files."""
