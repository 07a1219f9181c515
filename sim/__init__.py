"""Time-domain simulation: Preisach hysteresis, the piezo actuator, the paper scenario and closed-loop kernels."""

__all__: list[str] = []
