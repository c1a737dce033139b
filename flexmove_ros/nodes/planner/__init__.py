"""The planner node: its parameter table (``params``), its stream process (``stream_client`` its side,
``stream_process`` the process and its tick loop), moves from a ringing object (``ringing``) and
``auto_tune``."""
