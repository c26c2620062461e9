"""Recording and streaming the simulation to rerun (see the README and docs/)."""
