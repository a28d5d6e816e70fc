"""sparq-replay: dense human-in-the-loop RL logs for the SPARQ cube-picking task, replayable under any query policy."""

__version__ = "0.1.0"
