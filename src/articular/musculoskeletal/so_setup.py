"""A researcher's OpenSim static-optimisation setup (AnalyzeTool + StaticOptimization), read.

What articular's static optimisation takes from it: the actuator file(s) appended to the model
(``<force_set_files>``: reserves and residuals), the coordinates' low-pass cut-off, and the
time range (reported; the gait pipeline solves the stance). What it cannot honour is refused,
naming the setting — never silently replaced:

* ``activation_exponent`` other than 2 (articular's QP minimises Σ wᵢ·aᵢ²);
* ``use_muscle_physiology`` false (articular uses OpenSim's force–length–velocity force);
* ``replace_force_set`` true (it would remove the model's muscles);
* ``use_model_force_set`` false, or more than one actuator file (merge them into one ForceSet).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from articular.errors import InputError
from articular.musculoskeletal.opensim_session import read_setup_tool, setup_file_path

#: The activation exponent articular's quadratic programme implements.
SUPPORTED_ACTIVATION_EXPONENT = 2.0


@dataclass(frozen=True)
class SOSetup:
    """The settings of an SO setup file that articular uses.

    Attributes
    ----------
    path : Path
        The setup file.
    reserves : Path or None
        The actuator ForceSet of ``<force_set_files>`` (resolved against the setup's folder).
    lowpass_hz : float or None
        ``<lowpass_cutoff_frequency_for_coordinates>`` (Hz; ``None``: not filtered, OpenSim's −1).
    time_range : (float, float) or None
        ``<initial_time>``, ``<final_time>`` (s).
    """

    path: Path
    reserves: Path | None
    lowpass_hz: float | None
    time_range: tuple[float, float] | None

    def to_dict(self) -> dict[str, Any]:
        return {"path": str(self.path), "reserves": str(self.reserves) if self.reserves else None,
                "lowpass_hz": self.lowpass_hz, "time_range_s": list(self.time_range) if self.time_range else None}


def _number(p: Path, node: Any, tag: str) -> float | None:
    text = (node.findtext(tag) or "").strip()
    if not text:
        return None
    try:
        return float(text)
    except ValueError:
        raise InputError(f"{p}: <{tag}>{text}</{tag}> is not a number") from None


def _flag(node: Any, tag: str, default: bool) -> bool:
    text = (node.findtext(tag) or "").strip().lower()
    return default if not text else text == "true"


def read_so_setup(path: str | Path) -> SOSetup:
    """Read an OpenSim AnalyzeTool setup holding a ``StaticOptimization`` analysis.

    Raises
    ------
    InputError
        Not such a setup, a missing actuator file, or a setting articular cannot honour (see the
        module docstring), each naming the setting and what to do.
    """
    p, tool = read_setup_tool(path, "AnalyzeTool", "static optimisation (AnalyzeTool)")
    analyses = [a for a in tool.iter("StaticOptimization") if _flag(a, "on", True)]
    if not analyses:
        raise InputError(f"{p}: no StaticOptimization analysis (switched on) in its AnalysisSet; is this the "
                         "setup of OpenSim's static optimisation?")
    so = analyses[0]
    exponent = _number(p, so, "activation_exponent")
    if exponent is not None and exponent != SUPPORTED_ACTIVATION_EXPONENT:
        raise InputError(f"{p}: <activation_exponent>{exponent:g}</activation_exponent>: articular's static "
                         "optimisation minimises the sum of squared activations (exponent 2); set it to 2 or run "
                         "OpenSim's StaticOptimization for another exponent")
    if not _flag(so, "use_muscle_physiology", True):
        raise InputError(f"{p}: <use_muscle_physiology>false: articular's static optimisation uses the muscles' "
                         "force-length-velocity properties (OpenSim's default); set it to true")
    if not _flag(so, "use_model_force_set", True):
        raise InputError(f"{p}: <use_model_force_set>false is not supported: articular solves for the model's "
                         "muscles and the actuators of <force_set_files>")
    if _flag(tool, "replace_force_set", False):
        raise InputError(f"{p}: <replace_force_set>true would replace the model's muscles by the actuator files; "
                         "set it to false (the files are then added to the model, as reserves)")
    files = (tool.findtext("force_set_files") or "").split()
    if len(files) > 1:
        raise InputError(f"{p}: <force_set_files> names {len(files)} files ({', '.join(files)}); merge them into "
                         "one ForceSet file")
    reserves = setup_file_path(p, files[0]) if files else None
    if reserves is not None and not reserves.is_file():
        raise InputError(f"{p}: <force_set_files> resolves to {reserves}, which does not exist (paths are relative "
                         "to the setup's folder)")
    cut = _number(p, tool, "lowpass_cutoff_frequency_for_coordinates")
    t0, t1 = _number(p, tool, "initial_time"), _number(p, tool, "final_time")
    return SOSetup(path=p, reserves=reserves, lowpass_hz=cut if cut is not None and cut > 0 else None,
                   time_range=(t0, t1) if t0 is not None and t1 is not None else None)


__all__ = ["SOSetup", "SUPPORTED_ACTIVATION_EXPONENT", "read_so_setup"]
