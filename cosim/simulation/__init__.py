"""Simulating resolved systems: FMU instances and the exchange (execution), master algorithms,
the run loop and its results, the compiled fixed-step loop, and the at-rest check."""
