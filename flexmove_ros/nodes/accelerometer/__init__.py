"""The accelerometer node (``node``), its sources, one class each (``udp``, ``replay``, ``simulated``, on
what ``source`` gives them), and its parameter table (``params``)."""
