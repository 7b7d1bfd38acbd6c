"""OpenSim's own ``StaticOptimization`` (AnalyzeTool), run in a private folder and checked.

The reference that :func:`articular.musculoskeletal.static_optimization.run_static_optimization`
is verified against. OpenSim's ``run()`` returns true even when IPOPT failed on every frame:
the frames it failed on are read from its log (``failed_times_s``), and a run where all
failed raises.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from articular.io.motion import TimeSeries
from articular.musculoskeletal.opensim_id import (
    DEFAULT_LOWPASS_HZ,
)
from articular.musculoskeletal.opensim_session import (
    OpenSimToolError,
    _opensim_message,
    log_tail,
    opensim_log,
    opensim_module,
    prepare_out_dir,
    read_tool_output,
    run_tool,
)
from articular.musculoskeletal.so_inputs import (
    PreparedInputs,
    ReserveSpec,
    _actuator_unit,
    _frames,
    _trial_name,
    prepare_inputs,
    working_model,
)


_LOGGER = logging.getLogger("articular.static_optimization")

_FAILED_RE = re.compile(r"could not find a solution at time\s*=\s*([-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)")


def run_analyze_tool(inputs: PreparedInputs, model_path: str | Path, analyses: Sequence[Any], *,
                     out: Path, name: str, times: np.ndarray, lowpass_hz: float | None) -> str:
    """Run OpenSim's ``AnalyzeTool`` on the frames ``times`` with ``analyses``; returns its log.

    The tool is written as a setup XML in ``out`` and loaded back (the only way OpenSim loads the
    model, reserves and kinematics itself), with absolute paths, so nothing lands in the cwd.
    Start and end times aim a quarter frame late: OpenSim uses the last state at or before them.

    Raises
    ------
    OpenSimToolError
        The tool could not be built, or ``run()`` raised or returned false.
    """
    osim = opensim_module()
    tool = osim.AnalyzeTool()
    tool.setName(name)
    tool.setModelFilename(str(Path(model_path).expanduser().resolve()))
    if inputs.reserves_file is not None:
        files = osim.ArrayStr()
        files.append(str(inputs.reserves_file))
        tool.setForceSetFiles(files)
    tool.setReplaceForceSet(False)
    tool.setResultsDir(str(out))
    step = 0.25 * float(np.min(np.diff(times))) if len(times) > 1 else 0.0
    tool.setInitialTime(float(times[0]) + step)
    tool.setFinalTime(float(times[-1]) + step)
    tool.setCoordinatesFileName(str(inputs.coordinates_file))
    tool.setLowpassCutoffFrequency(-1.0 if lowpass_hz is None else float(lowpass_hz))
    tool.setExternalLoadsFileName(str(inputs.loads_file))
    for analysis in analyses:
        tool.getAnalysisSet().cloneAndAppend(analysis)
    setup = out / f"{name}_setup.xml"
    tool.printToXML(str(setup))
    with opensim_log() as sink:
        try:
            loaded = osim.AnalyzeTool(str(setup))
        except RuntimeError as exc:
            raise OpenSimToolError(f"{setup}: OpenSim could not set up the AnalyzeTool: "
                                   f"{_opensim_message(exc)}{log_tail(sink)}") from None
    return run_tool(loaded, "AnalyzeTool", str(inputs.coordinates_file), out / f"{name}_opensim.log")


@dataclass(frozen=True, eq=False)
class OpenSimStaticOptimization:
    """What OpenSim's ``StaticOptimization`` analysis wrote.

    Attributes
    ----------
    controls : TimeSeries
        Activations and reserve controls (``_activation.sto``).
    forces : TimeSeries
        Actuator forces (``_force.sto``, actuator columns only; N, N·m).
    failed_times_s : tuple of float
        Frames where IPOPT failed (OpenSim still writes a row and ``run()`` returns true).
    muscle_names, actuator_names : tuple of str
    reserves : str, Path, dict or None
    inputs : PreparedInputs
    log : str
    """

    controls: TimeSeries
    forces: TimeSeries
    failed_times_s: tuple[float, ...]
    muscle_names: tuple[str, ...]
    actuator_names: tuple[str, ...]
    model_path: Path
    reserves: ReserveSpec
    inputs: PreparedInputs
    lowpass_hz: float | None
    log: str = field(repr=False, default="")

    @property
    def time_s(self) -> np.ndarray:
        """Frame times (s)."""
        return self.forces.time_s

    @property
    def success(self) -> np.ndarray:
        """Frames OpenSim solved."""
        bad = np.array(self.failed_times_s)
        return np.array([not np.any(np.abs(bad - t) < 1e-6) for t in self.time_s], dtype=bool)

    @property
    def muscle_forces(self) -> TimeSeries:
        """Muscle forces (N)."""
        return self.forces.select(list(self.muscle_names))


def run_opensim_static_optimization(
    model_path: str | Path,
    coordinates: TimeSeries | str | Path,
    grf_mot_path: str | Path | None,
    grf_xml_path: str | Path,
    *,
    out_dir: str | Path,
    reserves: ReserveSpec = None,
    lowpass_hz: float | None = DEFAULT_LOWPASS_HZ,
    time_range: Sequence[float] | None = None,
    convergence: float = 1e-4,
    max_iterations: int = 100,
    use_muscle_physiology: bool = True,
    allow_failed_frames: bool = True,
) -> OpenSimStaticOptimization:
    """OpenSim's own ``StaticOptimization`` (AnalyzeTool), run in a private folder and checked.

    Same inputs as :func:`run_static_optimization`; OpenSim's defaults (activation exponent 2,
    model force set, convergence 1e-4, 100 iterations). Frames IPOPT failed on are read from
    the log into ``failed_times_s``.

    Raises
    ------
    OpenSimToolError
        The tool failed, wrote an incomplete result, or **every** frame failed (OpenSim's
        ``run()`` returns true even then); any failed frame unless ``allow_failed_frames``.
    """
    osim = opensim_module()
    out = prepare_out_dir(out_dir)
    model = working_model(model_path, reserves, rigid_tendon=False)
    trial = _trial_name(coordinates)
    inputs = prepare_inputs(model, coordinates, grf_mot_path, grf_xml_path, reserves, out, f"{trial}_osim_so")
    times = _frames(inputs, time_range)
    so = osim.StaticOptimization()
    so.setName("StaticOptimization")
    so.setUseModelForceSet(True)
    so.setActivationExponent(2.0)
    so.setUseMusclePhysiology(bool(use_muscle_physiology))
    so.setConvergenceCriterion(float(convergence))
    so.setMaxIterations(int(max_iterations))
    name = f"{trial}_osim"
    for suffix in ("activation", "force"):
        (out / f"{name}_StaticOptimization_{suffix}.sto").unlink(missing_ok=True)
    log = run_analyze_tool(inputs, model_path, [so], out=out, name=name, times=times, lowpass_hz=lowpass_hz)
    muscles = model.getMuscles()
    muscle_names = tuple(muscles.get(i).getName() for i in range(muscles.getSize()))
    acts = model.getActuators()
    names = tuple(acts.get(i).getName() for i in range(acts.getSize()))
    actuator_names = tuple(n for n in names if n not in set(muscle_names))
    units = {n: "N" for n in muscle_names} | {n: _actuator_unit(model, n) for n in actuator_names}
    forces = read_tool_output(out / f"{name}_StaticOptimization_force.sto", expected_time_s=times,
                              expected_labels=names, units=units, what="static optimization", log=log,
                              in_degrees=False)
    controls = read_tool_output(out / f"{name}_StaticOptimization_activation.sto", expected_time_s=times,
                                expected_labels=names, units=dict.fromkeys(names, "-"),
                                what="static optimization", log=log,
                                in_degrees=False)
    failed = tuple(sorted({float(m) for m in _FAILED_RE.findall(log)}))
    if failed:
        msg = (f"OpenSim static optimization failed at {len(failed)} of {len(times)} frame(s) (first at "
               f"t = {failed[0]:.6g} s) although run() reported success{log_tail(log)}")
        if len(failed) >= len(times) or not allow_failed_frames:
            raise OpenSimToolError(msg)
        _LOGGER.warning(msg)
    return OpenSimStaticOptimization(controls, forces, failed, muscle_names, actuator_names,
                                     Path(model_path).expanduser().resolve(), reserves, inputs, lowpass_hz, log)


__all__ = ["OpenSimStaticOptimization", "run_analyze_tool", "run_opensim_static_optimization"]
