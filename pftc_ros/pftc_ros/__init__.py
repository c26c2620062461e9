"""Passive fault-tolerant flight control: design, certificates, gains files (see the README and docs/)."""
