"""Writing the project's SSP files from the component metadata (one source of wiring).

The system structures in ``ssp/`` are generated, not hand-edited: each :class:`SystemSpec` below
lists its instances and connections, and the connectors with their types and units are taken
from the components' ``inputs``/``outputs`` ports (``quadsim.components.base.Port``), so a unit is
declared once, in the component. ``python -m quadsim.orchestrator.application.systems`` rewrites the files; a test
checks the committed files are up to date.

Conventions of the written files
--------------------------------
- SSP 1.0 (``version="1.0"``), prefixes ``ssd``/``ssc``/``ssv`` (libcosim's parser matches these
  literal prefixes, so they are kept even though the project's own reader works by namespace);
- FMUs by relative path (``../fmus/<Name>.fmu``, where ``quadsim build`` puts them);
- a ``DefaultExperiment`` with the OSP ``FixedStepAlgorithm`` annotation (libcosim needs one to
  choose its master algorithm) and per-component ``osp:StepSizeHint`` where a component runs
  slower than the base step;
- units declared once in ``ssd:Units`` and referenced by every Real connector.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from quadsim.ssp import SSP_DIR

from quadsim.components.catalogue import model_class
from quadsim.fmus._units import base_unit
from quadsim.orchestrator.base.atomic import atomic_write
from quadsim.orchestrator.ssp.namespaces import NS



@dataclass
class SystemSpec:
    """One system: instances (name -> FMU name), connections (``"a.x" -> "b.y"``), the
    default experiment and optional per-instance step-size hints (s)."""

    name: str
    description: str
    instances: dict[str, str]
    connections: list[tuple[str, str]]
    stop_time: float = 150.0
    step_size: float = 1e-3
    step_hints: dict[str, float] = field(default_factory=dict)
    parameter_set: str | None = None  # system-level .ssv binding (file name in ssp/)
    #: Gauss-Seidel order: the causal order of the thesis's signal flow (see below)
    order: tuple[str, ...] = ()


def _rotor(i: int) -> list[tuple[str, str]]:
    m = f"motor{i}"
    return [(f"{m}.omega", f"plant.omega_{i}"), (f"{m}.current", f"battery.current_{i}"),
            ("battery.v_batt", f"{m}.v_batt"), ("battery.i_avail", f"{m}.i_avail")]


_PLANT_TO_IMU = [(f"plant.{v}", f"imu.{v}") for v in (
    "x_ddot", "y_ddot", "z_ddot", "phi_dot", "theta_dot", "psi_dot", "phi", "theta", "psi")]
_IMU_TO_CONTROLLER = [
    ("imu.z_ddot_ned", "controller.z_ddot_meas"),
    ("imu.gyro_phi_dot", "controller.phi_dot_meas"),
    ("imu.gyro_theta_dot", "controller.theta_dot_meas"),
    ("imu.gyro_psi_dot", "controller.psi_dot_meas"),
    ("imu.phi_cf", "controller.phi_meas"),
    ("imu.theta_cf", "controller.theta_meas"),
]
_PILOT_TO_CONTROLLER = [(f"pilot.{v}", f"controller.{v}") for v in (
    "z_ref", "phi_ref", "theta_ref", "psi_dot_ref", "throttle", "stick_roll", "stick_pitch",
    "stick_yaw")]

SYSTEMS: dict[str, SystemSpec] = {}


def _register(spec: SystemSpec) -> SystemSpec:
    SYSTEMS[spec.name] = spec
    return spec


_register(SystemSpec(
    name="quadcopter",
    description="Closed loop of the thesis's Controller_Plant X_config model: "
                "pilot -> controller -> motors -> plant -> imu -> controller, motors <-> battery",
    instances={"pilot": "Pilot", "controller": "Controller", "motor1": "Motor", "motor2": "Motor",
               "motor3": "Motor", "motor4": "Motor", "battery": "Battery", "plant": "Plant",
               "imu": "Sensor"},
    connections=_PILOT_TO_CONTROLLER
    + [(f"controller.omega_cmd_{i}", f"motor{i}.omega_cmd") for i in range(1, 5)]
    + [c for i in range(1, 5) for c in _rotor(i)] + _PLANT_TO_IMU + _IMU_TO_CONTROLLER,
    parameter_set="quadcopter_thesis.ssv",
    # plant first (its outputs are states and step averages: nothing algebraic), then the
    # measurement chain imu -> controller in the same step (the dead-reckoned altitude then
    # integrates exactly the plant's velocity change), then the battery (it samples the
    # currents at the start of the step, thesis section 2.5.2), then the motors
    order=("pilot", "plant", "imu", "controller", "battery", "motor1", "motor2", "motor3",
           "motor4"),
))
_QUAD = SYSTEMS["quadcopter"]
_register(SystemSpec(
    name="quadcopter_wind",
    description="The quadcopter closed loop in moving air: the wind instance (steady wind, "
                "gusts, Dryden turbulence) drives the plant's wind_x, wind_y, wind_z",
    instances={**_QUAD.instances, "wind": "Wind"},
    connections=_QUAD.connections + [(f"wind.wind_{a}", f"plant.wind_{a}") for a in "xyz"],
    parameter_set=_QUAD.parameter_set,
    # the wind first (no inputs: its outputs depend on time only), then the closed loop's order
    order=("wind", *_QUAD.order),
))
_register(SystemSpec(
    name="ideal_loop",
    description="Closed loop without motors and battery (the thesis's Optimal_PID model): the "
                "controller's speed commands drive the plant's rotors directly (OC-A)",
    instances={"pilot": "Pilot", "controller": "Controller", "plant": "Plant", "imu": "Sensor"},
    connections=_PILOT_TO_CONTROLLER
    + [(f"controller.omega_cmd_{i}", f"plant.omega_{i}") for i in range(1, 5)]
    + _PLANT_TO_IMU + _IMU_TO_CONTROLLER,
    stop_time=5.0,
    order=("pilot", "plant", "imu", "controller"),
))
_register(SystemSpec(
    name="propulsion",
    description="Plant with four motors and the battery, open loop (Model_with_Battery_X): "
                "constant speed commands set as the motors' omega_cmd start values",
    instances={"motor1": "Motor", "motor2": "Motor", "motor3": "Motor", "motor4": "Motor",
               "battery": "Battery", "plant": "Plant"},
    connections=[c for i in range(1, 5) for c in _rotor(i)],
    stop_time=400.0,
    order=("plant", "battery", "motor1", "motor2", "motor3", "motor4"),
))
_register(SystemSpec(
    name="plant", description="The rigid-body plant alone, rotor speeds held at their start "
                              "values (the thesis's Basic_Simulink_Model models)",
    instances={"plant": "Plant"}, connections=[], stop_time=30.0))
_register(SystemSpec(
    name="motor", description="One motor alone (Motor_Model, Motor_Dynamics.slx)",
    instances={"motor": "Motor"}, connections=[], stop_time=0.2))
_register(SystemSpec(
    name="motor_battery",
    description="One motor fed by the battery (Battery_Motor.slx replay)",
    instances={"motor": "Motor", "battery": "Battery"},
    connections=[("battery.v_batt", "motor.v_batt"), ("battery.i_avail", "motor.i_avail")],
    stop_time=50.0))
_register(SystemSpec(
    name="imu", description="The IMU alone, at rest (the thesis's Sensors models)",
    instances={"imu": "Sensor"}, connections=[], stop_time=50.0))
_register(SystemSpec(
    name="stick",
    description="Real-world stick controller without a plant (RW_Simulink_Controller)",
    instances={"pilot": "Pilot", "controller": "Controller"},
    connections=_PILOT_TO_CONTROLLER, stop_time=20.0))


def _units_of(specs_classes: list[Any]) -> list[str]:
    units: set[str] = set()
    for cls in specs_classes:
        for port in (*cls.inputs, *cls.outputs):
            if port.unit:
                units.add(port.unit)
        for f in dataclasses.fields(cls.Params):
            if f.metadata.get("kind", "real") == "real" and f.metadata.get("unit"):
                units.add(f.metadata["unit"])
    return sorted(units)


def unit_xml(unit: str, indent: str) -> str:
    base = base_unit(unit)
    attrs = "" if base is None else "".join(f" {k}={quoteattr(v)}"
                                            for k, v in base.attributes().items())
    return f'{indent}<ssc:Unit name={quoteattr(unit)}><ssc:BaseUnit{attrs}/></ssc:Unit>\n'


def render_ssd(spec: SystemSpec) -> str:
    """The .ssd text of one system."""
    classes = {fmu: model_class(fmu) for fmu in set(spec.instances.values())}
    out = ['<?xml version="1.0" encoding="UTF-8"?>\n',
           '<!-- Generated by orchestrator/application/systems.py from the component metadata: '
           'do not edit. -->\n',
           f'<ssd:SystemStructureDescription xmlns:ssd="{NS["ssd"]}" xmlns:ssc="{NS["ssc"]}"'
           f' xmlns:ssv="{NS["ssv"]}" xmlns:osp="{NS["osp"]}" version="1.0"'
           f' name={quoteattr(spec.name)} generationTool="quadsim">\n',
           f'  <ssd:System name={quoteattr(spec.name)}'
           f' description={quoteattr(spec.description)}>\n']
    if spec.parameter_set:
        out.append('    <ssd:ParameterBindings>\n'
                   f'      <ssd:ParameterBinding source={quoteattr(spec.parameter_set)}/>\n'
                   '    </ssd:ParameterBindings>\n')
    out.append('    <ssd:Elements>\n')
    for inst, fmu in spec.instances.items():
        cls = classes[fmu]
        out.append(f'      <ssd:Component name={quoteattr(inst)}'
                   ' type="application/x-fmu-sharedlibrary"'
                   f' source="../fmus/{fmu}.fmu">\n        <ssd:Connectors>\n')
        for kind, ports in (("input", cls.inputs), ("output", cls.outputs)):
            for port in ports:
                unit = f' unit={quoteattr(port.unit)}' if port.unit else ""
                out.append(f'          <ssd:Connector name={quoteattr(port.name)} kind="{kind}">'
                           f'<ssc:Real{unit}/></ssd:Connector>\n')
        out.append('        </ssd:Connectors>\n')
        if inst in spec.step_hints:
            out.append('        <ssd:Annotations>\n'
                       '          <ssc:Annotation type="com.opensimulationplatform">'
                       f'<osp:StepSizeHint value="{spec.step_hints[inst]!r}"/></ssc:Annotation>\n'
                       '        </ssd:Annotations>\n')
        out.append('      </ssd:Component>\n')
    out.append('    </ssd:Elements>\n')
    if spec.connections:
        out.append('    <ssd:Connections>\n')
        for start, end in spec.connections:
            se, sc = start.split(".", 1)
            ee, ec = end.split(".", 1)
            out.append(f'      <ssd:Connection startElement={quoteattr(se)}'
                       f' startConnector={quoteattr(sc)}'
                       f' endElement={quoteattr(ee)} endConnector={quoteattr(ec)}/>\n')
        out.append('    </ssd:Connections>\n')
    out.append('  </ssd:System>\n  <ssd:Units>\n')
    for unit in _units_of(list(classes.values())):
        out.append(unit_xml(unit, "    "))
    out.append('  </ssd:Units>\n')
    out.append(f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{spec.stop_time!r}">\n'
               '    <ssd:Annotations>\n'
               '      <ssc:Annotation type="com.opensimulationplatform">\n'
               '        <osp:Algorithm>'
               f'<osp:FixedStepAlgorithm baseStepSize="{spec.step_size!r}"/></osp:Algorithm>\n'
               '      </ssc:Annotation>\n'
               '    </ssd:Annotations>\n'
               '  </ssd:DefaultExperiment>\n'
               '</ssd:SystemStructureDescription>\n')
    return "".join(out)


def render_ssv(name: str, values: dict[str, Any], units: dict[str, str],
               description: str = "") -> str:
    """An .ssv parameter set; ``values`` keyed ``"instance.variable"``."""
    out = ['<?xml version="1.0" encoding="UTF-8"?>\n',
           '<!-- Generated by orchestrator/application/systems.py: do not edit. -->\n',
           f'<ssv:ParameterSet xmlns:ssv="{NS["ssv"]}" xmlns:ssc="{NS["ssc"]}" version="1.0"'
           f' name={quoteattr(name)} description={quoteattr(description)}>\n  <ssv:Parameters>\n']
    for key, value in values.items():
        if isinstance(value, bool):
            body = f'<ssv:Boolean value="{str(value).lower()}"/>'
        elif isinstance(value, int):
            body = f'<ssv:Integer value="{value}"/>'
        else:
            unit = units.get(key, "")
            unit_attr = f' unit={quoteattr(unit)}' if unit else ""
            body = f'<ssv:Real value="{float(value)!r}"{unit_attr}/>'
        out.append(f'    <ssv:Parameter name={quoteattr(key)}>{body}</ssv:Parameter>\n')
    out.append('  </ssv:Parameters>\n</ssv:ParameterSet>\n')
    return "".join(out)


def parameter_values(spec: SystemSpec, changes: dict[str, Any] | None = None
                     ) -> tuple[dict[str, Any], dict[str, str]]:
    """Every physical Real parameter of every instance at its default (thesis) value, with
    ``changes`` applied; returns (values, units)."""
    values: dict[str, Any] = {}
    units: dict[str, str] = {}
    for inst, fmu in spec.instances.items():
        cls = model_class(fmu)
        for f in dataclasses.fields(cls.Params):
            if f.metadata.get("kind", "real") != "real":
                continue
            key = f"{inst}.{f.name}"
            values[key] = f.default
            units[key] = f.metadata.get("unit", "")
    for key, value in (changes or {}).items():
        if key not in values:
            raise KeyError(f"parameter set change {key!r} names no Real parameter of {spec.name}")
        values[key] = value
    return values, units


def si_changes() -> dict[str, Any]:
    """The SI fix of the kgf units: b in N/(rad/s)^2 (plant and controller), m = 0.284 kg, and the
    thesis's 0.1 kg/s air drag (Table 2.3)."""
    from quadsim.components import parameters as P
    return {"plant.b": P.B_SI, "controller.b": P.B_SI, "plant.m": P.MASS,
            "plant.Ax": P.AIR_DRAG_THESIS, "plant.Ay": P.AIR_DRAG_THESIS,
            "plant.Az": P.AIR_DRAG_THESIS}


def files() -> dict[str, str]:
    """Every generated file name (in ssp/) with its text."""
    out = {f"{name}.ssd": render_ssd(spec) for name, spec in SYSTEMS.items()}
    quad = SYSTEMS["quadcopter"]
    values, units = parameter_values(quad)
    out["quadcopter_thesis.ssv"] = render_ssv(
        "thesis", values, units,
        "As-wired values of the thesis's MATLAB scripts: reproduces the thesis figures")
    values, units = parameter_values(quad, si_changes())
    out["quadcopter_si.ssv"] = render_ssv(
        "si", values, units, "Physically consistent SI set (the thesis scripts give b in "
        "kgf/(rad/s)^2 and m = weight/g; this set uses N and the real mass): b in N/(rad/s)^2, "
        "m = 0.284 kg, air drag 0.1 kg/s (thesis Table 2.3)")
    return out


def write_all(directory: Path = SSP_DIR) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in files().items():
        path = directory / name
        atomic_write(path, lambda tmp, text=text: tmp.write_text(text, encoding="utf-8"))
        written.append(path)
    return written


def write_system(spec: SystemSpec, directory: Path) -> Path:
    """Write ``spec`` as ``<name>.ssd`` into ``directory`` (its parameter set beside it, when
    it names one of the project's) and return the file: a system of the project's components
    wired as one likes (e.g. :func:`learning_system`), to run or to make a fleet of."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    texts = {f"{spec.name}.ssd": render_ssd(spec)}
    if spec.parameter_set:
        texts[spec.parameter_set] = files()[spec.parameter_set]
    for name, text in texts.items():
        atomic_write(directory / name, lambda tmp, text=text: tmp.write_text(text, "utf-8"))
    return directory / f"{spec.name}.ssd"


def learning_system(*, controller: bool = False, wind: bool = False,
                    name: str | None = None) -> SystemSpec:
    """The plant, four motors, the battery and the IMU (and the wind), with the motors'
    ``omega_cmd`` free inputs; with ``controller``, the controller closes the loop from the
    IMU to the motors and its references (``z_ref``, ``phi_ref``, ``theta_ref``,
    ``psi_dot_ref``, ``throttle`` and the sticks) are the free inputs. The thesis's parameter
    values (the components' defaults); the order of the closed loop."""
    instances = {"plant": "Plant", "imu": "Sensor", "battery": "Battery",
                 **{f"motor{i}": "Motor" for i in range(1, 5)}}
    connections = [c for i in range(1, 5) for c in _rotor(i)] + _PLANT_TO_IMU
    order = ["plant", "imu", "battery", "motor1", "motor2", "motor3", "motor4"]
    if controller:
        instances["controller"] = "Controller"
        connections += _IMU_TO_CONTROLLER + [(f"controller.omega_cmd_{i}", f"motor{i}.omega_cmd")
                                             for i in range(1, 5)]
        order.insert(2, "controller")
    if wind:
        instances["wind"] = "Wind"
        connections += [(f"wind.wind_{a}", f"plant.wind_{a}") for a in "xyz"]
        order.insert(0, "wind")
    default = "hover" + ("_controller" if controller else "_motors") + ("_wind" if wind else "")
    return SystemSpec(name=name or default,
                      description="Plant, motors, battery and IMU"
                      + (" with the controller" if controller else "")
                      + (" in moving air" if wind else "")
                      + (": the controller's references are free inputs" if controller
                         else ": the motors' omega_cmd are free inputs"),
                      instances=instances, connections=connections, stop_time=10.0,
                      order=tuple(order))


#: the systems :func:`learning_system` makes, by name (not written to ssp/; their Gauss-Seidel
#: order is the one any system of the same instances runs in, see ``assemble.causal_order``)
LEARNING_SYSTEMS: dict[str, SystemSpec] = {
    spec.name: spec for spec in (learning_system(controller=c, wind=w)
                                 for c in (False, True) for w in (False, True))}


if __name__ == "__main__":  # pragma: no cover
    import logging
    logging.basicConfig(level=logging.INFO)
    for p in write_all():
        logging.getLogger(__name__).info("wrote %s", p)
