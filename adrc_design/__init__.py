"""adrc-design: design, analysis and automatic tuning of Linear ADRC."""

__all__: list[str] = []
