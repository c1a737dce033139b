"""The accelerometer node: its sources (FA101 over UDP, a CSV replay, the simulated rig) and its
parameter table (``params``)."""
