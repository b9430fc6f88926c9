"""The package's exceptions."""


class InvalidArgument(ValueError):
    """An argument was refused (where ``ehss_sim`` exits with status 2).

    ``argument`` is the name of the Python argument; the message is ``"<argument>: <why>"``.
    """

    def __init__(self, argument, message):
        super().__init__(message)
        self.argument = argument


class SimulationError(RuntimeError):
    """A simulation failed (where ``ehss_sim`` exits with status 3): it diverged, CVODE gave
    up, or the state became non-finite.

    ``time_s`` is the simulated time of the last output row, ``reason`` what stopped the run;
    ``result`` the :class:`backstep.ehss.SimulationResult` of the rows until then.
    """

    def __init__(self, time_s, reason, result=None):
        super().__init__(f"simulation failed after t = {time_s:g} s: {reason}")
        self.time_s = time_s
        self.reason = reason
        self.result = result
