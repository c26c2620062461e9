"""ADMIRE aircraft models, actuators and sensors (see the README and docs/)."""
