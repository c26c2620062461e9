"""Actuator fault specifications and the fault-injection service (see the README and docs/)."""
