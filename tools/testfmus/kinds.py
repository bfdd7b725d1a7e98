"""Build the C test FMUs of other kinds: FMI 3.0 co-simulation, model exchange (FMI 2.0 and 3.0),
early termination and String ports (sources in ``c/``; gcc + fmpy's FMI headers).

=================  =========  =====  =========================================================
kind               FMI        type   what it tests
=================  =========  =====  =========================================================
``alltypes3``      3.0        CS     every FMI 3.0 type, arrays (1-D and 2-D), String ports,
                                     Enumeration, FMU state, early stop (``stop_time``)
``alltypes3clock`` 3.0        CS     the same binary with a Clock input declared (unsupported)
``ball``           2.0        ME     bouncing ball: state event (h = 0) and time event (t_kick)
``ball3``          3.0        ME     the same ball in FMI 3.0
``badball``        2.0        ME     the ball compiled with -DFAULTS: parameter ``fault`` makes the event
                                     iteration never converge (1), der(v) NaN (2), the derivatives
                                     call (3) or the event indicators call (4) fail from ``t_fault`` on
``badball3``       3.0        ME     the same in FMI 3.0
``stopper``        2.0        CS     fmi2Discard + fmi2Terminated at ``stop_time``; String ports
=================  =========  =====  =========================================================

``build_kind(kind, out_dir) -> Path``; the equations are in each C file's header comment.
"""
from __future__ import annotations

from pathlib import Path

from .compile import compile_fmu

_GEN = 'generationTool="armcosim tests (gcc)"'

_ALLTYPES3_VARS = """
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" description="simulation time"/>
    <Float64 name="k" valueReference="1" causality="parameter" variability="tunable" start="2" unit="1" description="gain"/>
    <Float64 name="u" valueReference="2" causality="input" start="1 2 3" unit="m" description="input vector"><Dimension start="3"/></Float64>
    <Float64 name="y" valueReference="3" causality="output" unit="m" description="y = k*u"><Dimension start="3"/></Float64>
    <Float64 name="x" valueReference="4" causality="output" unit="m.s" description="integral of u[1]"/>
    <Float32 name="f32_in" valueReference="5" causality="input" start="0" description="Float32 input"/>
    <Float32 name="f32_out" valueReference="6" causality="output" description="0.5*f32_in"/>
    <Int8 name="i8_in" valueReference="7" causality="input" variability="discrete" start="0"/>
    <Int8 name="i8_out" valueReference="8" causality="output" variability="discrete" description="i8_in + 1"/>
    <UInt8 name="u8_in" valueReference="9" causality="input" variability="discrete" start="0"/>
    <UInt8 name="u8_out" valueReference="10" causality="output" variability="discrete"/>
    <Int16 name="i16_in" valueReference="11" causality="input" variability="discrete" start="0"/>
    <Int16 name="i16_out" valueReference="12" causality="output" variability="discrete"/>
    <UInt16 name="u16_in" valueReference="13" causality="input" variability="discrete" start="0"/>
    <UInt16 name="u16_out" valueReference="14" causality="output" variability="discrete"/>
    <Int32 name="i32_in" valueReference="15" causality="input" variability="discrete" start="0"/>
    <Int32 name="i32_out" valueReference="16" causality="output" variability="discrete"/>
    <UInt32 name="u32_in" valueReference="17" causality="input" variability="discrete" start="0"/>
    <UInt32 name="u32_out" valueReference="18" causality="output" variability="discrete"/>
    <Int64 name="i64_in" valueReference="19" causality="input" variability="discrete" start="0"/>
    <Int64 name="i64_out" valueReference="20" causality="output" variability="discrete"/>
    <UInt64 name="u64_in" valueReference="21" causality="input" variability="discrete" start="0"/>
    <UInt64 name="u64_out" valueReference="22" causality="output" variability="discrete"/>
    <Boolean name="b_in" valueReference="23" causality="input" variability="discrete" start="false"/>
    <Boolean name="b_out" valueReference="24" causality="output" variability="discrete" description="not b_in"/>
    <String name="s_in" valueReference="25" causality="input" variability="discrete"><Start value=""/></String>
    <String name="s_out" valueReference="26" causality="output" variability="discrete" description="prefix + s_in"/>
    <String name="prefix" valueReference="27" causality="parameter" variability="tunable"><Start value="got "/></String>
    <Enumeration name="e_in" valueReference="28" declaredType="Mode" causality="input" variability="discrete" start="1"/>
    <Enumeration name="e_out" valueReference="29" declaredType="Mode" causality="output" variability="discrete"/>
    <Float64 name="m" valueReference="30" causality="output" description="[[k, 2k], [3k, time]]"><Dimension start="2"/><Dimension start="2"/></Float64>
    <Float64 name="stop_time" valueReference="31" causality="parameter" variability="fixed" start="1e300" unit="s" description="the FMU asks to terminate at this time"/>
    <Int32 name="steps" valueReference="32" causality="output" variability="discrete" description="completed steps"/>{extra}
"""

_ALLTYPES3_OUTPUTS = [(3, "2"), (4, ""), (6, "5"), (8, "7"), (10, "9"), (12, "11"), (14, "13"), (16, "15"),
                      (18, "17"), (20, "19"), (22, "21"), (24, "23"), (26, "25"), (29, "28"), (30, ""), (32, "")]


def _alltypes3(name: str, *, clock: bool = False) -> str:
    extra = ('\n    <Clock name="tick" valueReference="40" causality="input" intervalVariability="constant" '
             'intervalDecimal="0.1"/>') if clock else ""
    outs = "\n".join(f'    <Output valueReference="{vr}" dependencies="{d}"/>' if d else
                     f'    <Output valueReference="{vr}" dependencies=""/>' for vr, d in _ALLTYPES3_OUTPUTS)
    inits = "\n".join(f'    <InitialUnknown valueReference="{vr}"/>' for vr, _ in _ALLTYPES3_OUTPUTS)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="{name}" instantiationToken="{{a1b2c3d4-0000-4000-8000-0000000000a3}}"
  description="FMI 3.0 co-simulation test FMU with every type and arrays" {_GEN} variableNamingConvention="structured">
  <CoSimulation modelIdentifier="AllTypes3" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true"
    canSerializeFMUState="true" hasEventMode="{'true' if clock else 'false'}"/>
  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m.s"><BaseUnit m="1" s="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <EnumerationType name="Mode"><Item name="off" value="1"/><Item name="slow" value="2"/><Item name="fast" value="3"/></EnumerationType>
  </TypeDefinitions>
  <LogCategories><Category name="logEvents"/><Category name="logStatusError"/></LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>{_ALLTYPES3_VARS.format(extra=extra)}  </ModelVariables>
  <ModelStructure>
{outs}
{inits}
  </ModelStructure>
</fmiModelDescription>
"""


_BALL_PARAMS = [("g", 5, "9.81", "m/s2", "gravity"), ("e", 6, "0.7", "1", "coefficient of restitution"),
                ("h0", 7, "1", "m", "initial height"), ("v0", 8, "0", "m/s", "initial velocity"),
                ("t_kick", 9, "1.2", "s", "time of the kick (time event)"),
                ("dv_kick", 10, "3", "m/s", "velocity added by the kick")]
#: the parameters of the faulty ball (ball.c compiled with -DFAULTS)
_FAULT_PARAMS = [("fault", 14, "0", "1", "0 none, 1 event iteration never converges, 2 der(v) NaN, "
                  "3 derivatives call fails, 4 event indicators call fails (2-4 from t_fault on)"),
                 ("t_fault", 15, "0.5", "s", "time from which faults 2-4 act")]


# the ball's units, log categories and default experiment, the same in 2.0 and 3.0
_BALL_HEAD = """  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories><Category name="logEvents"/><Category name="logStatusError"/></LogCategories>
  <DefaultExperiment startTime="0" stopTime="2" tolerance="1e-8"/>
"""


def _ball2(name: str, *, faults: bool = False) -> str:
    params = "\n".join(
        f'    <ScalarVariable name="{n}" valueReference="{vr}" causality="parameter" variability="fixed" '
        f'initial="exact" description="{d}"><Real start="{s}" unit="{u}"/></ScalarVariable>'
        for n, vr, s, u, d in _BALL_PARAMS)
    # (after the outputs, so the ModelStructure indices stay those of the ball)
    extra = "".join(
        f'\n    <ScalarVariable name="{n}" valueReference="{vr}" causality="parameter" variability="fixed" '
        f'initial="exact" description="{d}"><Real start="{s}" unit="{u}"/></ScalarVariable>'
        for n, vr, s, u, d in (_FAULT_PARAMS if faults else []))
    guid, ident = ("d2", "BadBall") if faults else ("b2", "Ball")
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{{a1b2c3d4-0000-4000-8000-0000000000{guid}}}"
  description="bouncing ball (model exchange only): state event at h = 0, time event at t_kick" {_GEN}
  variableNamingConvention="structured" numberOfEventIndicators="1">
  <ModelExchange modelIdentifier="{ident}" canGetAndSetFMUstate="true"/>
{_BALL_HEAD}  <ModelVariables>
    <ScalarVariable name="h" valueReference="1" causality="output" variability="continuous" initial="calculated" description="height"><Real unit="m"/></ScalarVariable>
    <ScalarVariable name="der(h)" valueReference="2" causality="local" variability="continuous" initial="calculated"><Real unit="m/s" derivative="1"/></ScalarVariable>
    <ScalarVariable name="v" valueReference="3" causality="output" variability="continuous" initial="calculated" description="velocity"><Real unit="m/s"/></ScalarVariable>
    <ScalarVariable name="der(v)" valueReference="4" causality="local" variability="continuous" initial="calculated"><Real unit="m/s2" derivative="3"/></ScalarVariable>
{params}
    <ScalarVariable name="bounces" valueReference="11" causality="output" variability="discrete" initial="calculated" description="number of bounces"><Integer/></ScalarVariable>
    <ScalarVariable name="kicked" valueReference="12" causality="output" variability="discrete" initial="calculated" description="the kick happened"><Boolean/></ScalarVariable>{extra}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="3" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies=""/>
    </Outputs>
    <Derivatives>
      <Unknown index="2" dependencies="3"/>
      <Unknown index="4" dependencies=""/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="1" dependencies="7"/>
      <Unknown index="2" dependencies="8"/>
      <Unknown index="3" dependencies="8"/>
      <Unknown index="4" dependencies="5"/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies=""/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def _ball3(name: str, *, faults: bool = False) -> str:
    params = "\n".join(
        f'    <Float64 name="{n}" valueReference="{vr}" causality="parameter" variability="fixed" start="{s}" '
        f'unit="{u}" description="{d}"/>' for n, vr, s, u, d in _BALL_PARAMS + (_FAULT_PARAMS if faults else []))
    guid, ident = ("d3", "BadBall3") if faults else ("b3", "Ball3")
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="{name}" instantiationToken="{{a1b2c3d4-0000-4000-8000-0000000000{guid}}}"
  description="bouncing ball (model exchange only, FMI 3.0): state event at h = 0, time event at t_kick" {_GEN}
  variableNamingConvention="structured">
  <ModelExchange modelIdentifier="{ident}" canGetAndSetFMUState="true"/>
{_BALL_HEAD}  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="h" valueReference="1" causality="output" variability="continuous" initial="calculated" unit="m" description="height"/>
    <Float64 name="der(h)" valueReference="2" causality="local" variability="continuous" initial="calculated" unit="m/s" derivative="1"/>
    <Float64 name="v" valueReference="3" causality="output" variability="continuous" initial="calculated" unit="m/s" description="velocity"/>
    <Float64 name="der(v)" valueReference="4" causality="local" variability="continuous" initial="calculated" unit="m/s2" derivative="3"/>
{params}
    <Int32 name="bounces" valueReference="11" causality="output" variability="discrete" initial="calculated" description="number of bounces"/>
    <Boolean name="kicked" valueReference="12" causality="output" variability="discrete" initial="calculated" description="the kick happened"/>
    <Float64 name="z" valueReference="13" causality="local" variability="continuous" initial="calculated" unit="m" description="event indicator (= h)"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1"/>
    <Output valueReference="3"/>
    <Output valueReference="11"/>
    <Output valueReference="12"/>
    <ContinuousStateDerivative valueReference="2"/>
    <ContinuousStateDerivative valueReference="4"/>
    <InitialUnknown valueReference="1"/>
    <InitialUnknown valueReference="2"/>
    <InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="4"/>
    <InitialUnknown valueReference="11"/>
    <InitialUnknown valueReference="12"/>
    <EventIndicator valueReference="13"/>
  </ModelStructure>
</fmiModelDescription>
"""


def _stopper(name: str) -> str:
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{{a1b2c3d4-0000-4000-8000-0000000000c2}}"
  description="asks to stop at stop_time (fmi2Discard + fmi2Terminated); String ports" {_GEN}
  variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Stopper" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions><Unit name="s"><BaseUnit s="1"/></Unit></UnitDefinitions>
  <LogCategories><Category name="logAll"/><Category name="logStatusDiscard"/></LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous" initial="calculated" description="y = time"><Real unit="s"/></ScalarVariable>
    <ScalarVariable name="stop_time" valueReference="1" causality="parameter" variability="fixed" initial="exact" description="time at which the FMU asks to stop"><Real start="0.5" unit="s"/></ScalarVariable>
    <ScalarVariable name="terminate" valueReference="2" causality="parameter" variability="fixed" initial="exact" description="at stop_time: terminate (true) or only discard (false)"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="note" valueReference="3" causality="input" variability="discrete" description="a String input"><String start=""/></ScalarVariable>
    <ScalarVariable name="echo" valueReference="4" causality="output" variability="discrete" initial="calculated" description="label + ':' + note"><String/></ScalarVariable>
    <ScalarVariable name="label" valueReference="5" causality="parameter" variability="tunable" initial="exact" description="a String parameter"><String start="stopper"/></ScalarVariable>
    <ScalarVariable name="steps" valueReference="6" causality="output" variability="discrete" initial="calculated" description="completed steps"><Integer/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="5" dependencies="4"/>
      <Unknown index="7" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="1" dependencies=""/>
      <Unknown index="5" dependencies="4 6"/>
      <Unknown index="7" dependencies=""/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


# kind -> (source, identifier, FMI version, defines, modelDescription writer, default name)
KINDS = {
    "alltypes3": ("alltypes3.c", "AllTypes3", 3, (), _alltypes3, "AllTypes3"),
    "alltypes3clock": ("alltypes3.c", "AllTypes3", 3, (), lambda n: _alltypes3(n, clock=True), "AllTypes3Clock"),
    "ball": ("ball.c", "Ball", 2, (), _ball2, "Ball"),
    "ball3": ("ball.c", "Ball3", 3, ("FMI3",), _ball3, "Ball3"),
    "badball": ("ball.c", "BadBall", 2, ("FAULTS",), lambda n: _ball2(n, faults=True), "BadBall"),
    "badball3": ("ball.c", "BadBall3", 3, ("FMI3", "FAULTS"), lambda n: _ball3(n, faults=True), "BadBall3"),
    "stopper": ("stopper.c", "Stopper", 2, (), _stopper, "Stopper"),
}


def build_kind(kind: str, out_dir: str | Path, *, name: str | None = None) -> Path:
    """Compile test FMU ``kind`` (see the table above) into ``out_dir/NAME.fmu``."""
    src, ident, version, defines, writer, default = KINDS[kind]
    name = name or default
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return compile_fmu(out_dir / f"{name}.fmu", source=src, identifier=ident, model_description=writer(name),
                       platform_dir="x86_64-linux" if version == 3 else "linux64",
                       flags=("-O2", "-std=c99", "-Wall", "-Werror", "-Wno-unused-parameter",
                              *(f"-D{d}" for d in defines)), what=kind)
