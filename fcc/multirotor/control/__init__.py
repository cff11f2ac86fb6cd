"""The multirotor's control chain: position -> acceleration (FL or FF-PID) -> attitude -> mixer."""
