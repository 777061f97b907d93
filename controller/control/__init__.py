"""Driving one robot: the 40 ms control loop (``loop``) and ``drive()``, which connects a planner to an
``arcos`` client and reconnects when the link drops (``drive``)."""
