"""The ``[scenario]`` configuration table: the time-domain scenario and the report's study grid.

::

    [scenario]                      # defaults: the paper's scenario (adrc_design.paper.scenario)
    duration = 500e-6               # s, a whole number of samples design.h
    amplitude = 0.7                 # reference amplitude, (0, 1]
    frequency = 20e3                # Hz
    reference_gaps = true           # the paper's one-sample gaps at the segment boundaries
    noise_amplitude = 1e-6          # reference units, >= 0
    seed = 0                        # noise seed, integer >= 0
    robustness = true               # run the robustness study in the report
    hysteresis_scales = [0.8, 1.2]  # the report's (modest) study grid; 1 / 0 / 1 are added
    hysteresis_shifts = [-0.05, 0.05]
    b_scales = [0.7, 1.3]

The sample time is the design's ``h`` (the built-in case's 10 ns for a continuous design, which the
time-domain section then discretizes at that ``h``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from adrc_design.errors import ConfigError
from adrc_design.paper import constants as C
from adrc_design.paper.scenario import paper_scenario

from ._fields import check_keys, get_bool, get_number, get_number_list

__all__ = ["ScenarioConfig", "parse_scenario", "REPORT_SWEEPS"]

#: the report's default robustness grid (the nominal point is added to each sweep)
REPORT_SWEEPS = C.REPORT_SWEEPS

_KEYS = ("duration", "amplitude", "frequency", "reference_gaps", "noise_amplitude", "seed",
         "robustness", "hysteresis_scales", "hysteresis_shifts", "b_scales")


@dataclass(frozen=True)
class ScenarioConfig:
    """Validated ``[scenario]`` table (see the module docstring)."""

    duration: float = C.DURATION
    amplitude: float = C.AMPLITUDE
    frequency: float = C.FREQUENCY
    reference_gaps: bool = C.REFERENCE_GAPS
    noise_amplitude: float = C.NOISE_AMPLITUDE
    seed: int = 0
    h: float = C.H
    robustness: bool = True
    hysteresis_scales: tuple = REPORT_SWEEPS["hysteresis_scale"]
    hysteresis_shifts: tuple = REPORT_SWEEPS["hysteresis_shift"]
    b_scales: tuple = REPORT_SWEEPS["b_scale"]

    def scenario(self):
        """The :class:`sim.scenario.Scenario` (paper events and windows, these settings).

        Returns
        -------
        sim.scenario.Scenario
        """
        return paper_scenario(h=self.h, duration=self.duration, amplitude=self.amplitude,
                              frequency=self.frequency, reference_gaps=self.reference_gaps,
                              noise_amplitude=self.noise_amplitude, seed=self.seed)

    def sweeps(self) -> dict:
        """The robustness study grid ``{parameter: values}``."""
        return {"hysteresis_scale": self.hysteresis_scales,
                "hysteresis_shift": self.hysteresis_shifts, "b_scale": self.b_scales}

    def to_dict(self) -> dict:
        """JSON-ready."""
        return {"duration": self.duration, "amplitude": self.amplitude,
                "frequency": self.frequency, "reference_gaps": self.reference_gaps,
                "noise_amplitude": self.noise_amplitude, "seed": self.seed, "h": self.h,
                "robustness": self.robustness,
                "hysteresis_scales": list(self.hysteresis_scales),
                "hysteresis_shifts": list(self.hysteresis_shifts),
                "b_scales": list(self.b_scales)}



def parse_scenario(table: Mapping, path: str, parsed: dict) -> ScenarioConfig:
    """``[scenario]``: validate (key paths in messages) and build a :class:`ScenarioConfig`."""
    check_keys(table, _KEYS, path)
    d = ScenarioConfig()
    design = parsed["design"]
    h = float(design.h) if design.h is not None else C.H
    duration = get_number(table, "duration", path, d.duration, positive=True)
    n = duration / h
    if abs(n - round(n)) > 1e-6 * max(1.0, n) or round(n) < 2:
        raise ConfigError(f"{path}.duration must be a whole number (>= 2) of samples "
                          f"h = {h:g} s, got {duration!r}")
    amplitude = get_number(table, "amplitude", path, d.amplitude, positive=True)
    if amplitude > 1:
        raise ConfigError(f"{path}.amplitude must be in (0, 1], got {amplitude!r}")
    frequency = get_number(table, "frequency", path, d.frequency, positive=True)
    noise = get_number(table, "noise_amplitude", path, d.noise_amplitude, minimum=0.0)
    seed = get_number(table, "seed", path, d.seed, integer=True, minimum=0)
    scales = get_number_list(table, "hysteresis_scales", path, d.hysteresis_scales)
    if any(v <= 0 for v in scales):
        raise ConfigError(f"{path}.hysteresis_scales must all be > 0, got {list(scales)}")
    shifts = get_number_list(table, "hysteresis_shifts", path, d.hysteresis_shifts)
    bsc = get_number_list(table, "b_scales", path, d.b_scales)
    if any(v <= 0 for v in bsc):
        raise ConfigError(f"{path}.b_scales must all be > 0, got {list(bsc)}")
    return ScenarioConfig(duration=duration, amplitude=amplitude, frequency=frequency,
                          reference_gaps=get_bool(table, "reference_gaps", path, C.REFERENCE_GAPS),
                          noise_amplitude=noise, seed=seed, h=h,
                          robustness=get_bool(table, "robustness", path, True),
                          hysteresis_scales=tuple(scales), hysteresis_shifts=tuple(shifts),
                          b_scales=tuple(bsc))
