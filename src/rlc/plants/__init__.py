"""Truth models that the simulator integrates and the controller never sees."""
