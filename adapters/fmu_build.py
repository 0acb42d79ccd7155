"""Build the robot compliance model of a resource as an FMU (FMI 2.0 ME+CS, or FMI 3.0 ME+CS).

Per-model data -- kinematics, masses and centres of mass, the tool, the compliance tables, value
references -- are generated into ``model_data.h`` from the same variable list that renders
``modelDescription.xml``; the hand-written C in ``fmu/`` (the model and the FMI glue) is compiled with the
system C compiler against the official FMI headers vendored in ``fmu/include/``. Both are package data of
``stiffmill.fmu``, found with :mod:`importlib.resources`, so a wheel builds FMUs as a checkout does. The FMU
carries its C sources (and ``buildDescription.xml``) so that importers can rebuild it on other platforms.
No Python runs inside the FMU.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from importlib import metadata, resources
from pathlib import Path

import numpy as np

from stiffmill.core.compliance import COEFFICIENT_NAMES
from stiffmill.core.errors import FmuBuildError, InputError
from stiffmill.core.resource import Resource

__all__ = ["Variable", "variables", "build_fmu", "FMU_SOURCES", "FMI_HEADERS", "model_description", "model_data_header"]

# the package stiffmill.fmu: fmu/ in a checkout and an editable install, package data in a wheel
FMU_SOURCES = resources.files("stiffmill.fmu")
C_SOURCES = ("compliance_model.c", "compliance_model.h", "fmi2_glue.c", "fmi3_glue.c")
FMI_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
               3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
MODEL_IDENTIFIER = "stiffmill_compliance"
HOME = np.radians([0.0, -90.0, 90.0, 0.0, 0.0, 0.0])
UNITS = {"rad": {"rad": 1}, "N": {"kg": 1, "m": 1, "s": -2}, "N.m": {"kg": 1, "m": 2, "s": -2}, "m": {"m": 1},
         "m/s2": {"m": 1, "s": -2}}


@dataclass(frozen=True)
class Variable:
    name: str
    vr: int
    causality: str  # input, output, parameter
    variability: str  # continuous, tunable, fixed
    start: float | None
    unit: str | None
    description: str


def variables(resource: Resource) -> list[Variable]:
    """The FMU's variables, in value-reference order (the same order as ``model_data.h``)."""
    comp = resource.compliance
    out: list[Variable] = []
    for i in range(6):
        out.append(Variable(f"q{i + 1}", len(out), "input", "continuous", float(HOME[i]), "rad", f"joint value A{i + 1}"))
    for k in "xyz":
        out.append(Variable(f"F{k}", len(out), "input", "continuous", 0.0, "N", f"process force at the TCP, {k} (base frame)"))
    for i in range(6):
        out.append(Variable(f"tau{i + 1}", len(out), "output", "continuous", None, "N.m", f"joint torque A{i + 1} (Eq. 5)"))
    for i in range(6):
        out.append(Variable(f"dq{i + 1}", len(out), "output", "continuous", None, "rad", f"joint deflection A{i + 1} (Eq. 6)"))
    for k in "xyz":
        out.append(Variable(f"d{k}", len(out), "output", "continuous", None, "m", f"TCP deviation {k} (Eq. 9, base frame)"))
    out.append(Variable("deviation", len(out), "output", "continuous", None, "m", "|dx| (Eq. 10)"))
    for k, g in zip("xyz", resource.gravity_base):
        out.append(Variable(f"g_{k}", len(out), "parameter", "tunable", float(g), "m/s2", f"gravity {k} (base frame)"))
    for j in range(6):
        for c, name in enumerate(COEFFICIENT_NAMES):
            out.append(Variable(f"{name}_{j + 1}", len(out), "parameter", "tunable", float(comp.coefficients[j, c]), None,
                                f"compliance coefficient {name} of A{j + 1} (Eq. 6, torque in {comp.torque_unit}, deflection in {comp.deflection_unit})"))
    for j in range(6):
        out.append(Variable(f"S_min_{j + 1}", len(out), "parameter", "tunable", float(comp.s_min[j]), None,
                            f"lower band limit of A{j + 1} ({comp.torque_unit})"))
    for j in range(6):
        out.append(Variable(f"S_max_{j + 1}", len(out), "parameter", "tunable", float(comp.s_max[j]), None,
                            f"upper band limit of A{j + 1} ({comp.torque_unit})"))
    out.append(Variable("torque_scale", len(out), "parameter", "fixed", comp.torque_scale, None,
                        f"N.m -> the compliance tables' torque unit ({comp.torque_unit})"))
    out.append(Variable("deflection_scale", len(out), "parameter", "fixed", comp.deflection_scale, None,
                        f"the compliance tables' deflection unit ({comp.deflection_unit}) -> rad"))
    return out


VR = {"inputs": 0, "outputs": 9, "gravity": 25, "coeff": 28, "smin": 76, "smax": 82, "torque_scale": 88, "deflection_scale": 89}


def _g(x) -> str:
    return format(float(x), ".17g")


def _arr(a) -> str:
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        return "{" + ", ".join(_g(x) for x in a) + "}"
    return "{" + ", ".join(_arr(r) for r in a) + "}"


def _token(resource: Resource, fmi: int) -> str:
    h = [repr(v) for v in variables(resource)]
    r = resource.robot
    for arr in (r.kinematics.placements, r.kinematics.axes, r.kinematics.flange, r.masses.masses_kg, r.masses.com_m,
                resource.tool.flange_to_tcp, resource.tool.com_m, [resource.tool.mass_kg]):
        h.append(np.asarray(arr, dtype=float).tobytes().hex())
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"stiffmill-fmu/{fmi}/" + "|".join(h))) + "}"


def model_data_header(resource: Resource, token: str) -> str:
    """``model_data.h``: identity, value references, names and the model's data as a C initializer."""
    r, tool, comp = resource.robot, resource.tool, resource.compliance
    kin = r.kinematics
    tcp_in_6 = (kin.flange @ tool.flange_to_tcp)[:3, 3]
    ee_in_6 = kin.flange[:3, :3] @ tool.com_m + kin.flange[:3, 3]
    vs = variables(resource)
    inputs = [v for v in vs if v.causality == "input"]
    assert [v.vr for v in vs if v.name == "g_x"] == [VR["gravity"]] and vs[-1].vr == VR["deflection_scale"]
    return "\n".join([
        "/* generated by stiffmill.adapters.fmu_build -- per-model data of the compliance FMU */",
        "#ifndef STIFFMILL_MODEL_DATA_H", "#define STIFFMILL_MODEL_DATA_H",
        f'#define SM_GUID "{token}"', f'#define SM_MODEL_NAME "{r.name} compliance ({comp.units})"',
        "#define SM_N_INPUTS 9", "#define SM_N_OUTPUTS 16",
        f"#define SM_VR_GRAVITY {VR['gravity']}", f"#define SM_VR_COEFF {VR['coeff']}", f"#define SM_VR_SMIN {VR['smin']}",
        f"#define SM_VR_SMAX {VR['smax']}", f"#define SM_VR_TORQUE_SCALE {VR['torque_scale']}",
        f"#define SM_VR_DEFLECTION_SCALE {VR['deflection_scale']}",
        f"#define SM_N_VARIABLES {len(vs)}",
        "static const char *const sm_input_names[SM_N_INPUTS] = {" + ", ".join(f'"{v.name}"' for v in inputs) + "};",
        "static const double sm_input_start[SM_N_INPUTS] = " + _arr([v.start for v in inputs]) + ";",
        "#define SM_MODEL_DATA { \\",
        f"    {_arr(kin.placements.reshape(6, 16))}, \\",
        f"    {_arr(kin.axes)}, \\",
        f"    {_arr(tcp_in_6)}, {_arr(ee_in_6)}, \\",
        f"    {_arr(r.masses.masses_kg)}, {_arr(r.masses.com_m)}, {_g(tool.mass_kg)}, \\",
        f"    {_arr(kin.lower)}, {_arr(kin.upper)}, \\",
        f"    {_arr(resource.gravity_base)}, {_arr(comp.coefficients)}, {_arr(comp.s_min)}, {_arr(comp.s_max)}, \\",
        f"    {_g(comp.torque_scale)}, {_g(comp.deflection_scale)} }}",
        "#endif", ""])


def _esc(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def _units_variables(units: str, rows: list[str]) -> str:
    """UnitDefinitions, DefaultExperiment and ModelVariables: the same shape in FMI 2 and 3."""
    return (f"  <UnitDefinitions>\n{units}\n  </UnitDefinitions>\n"
            '  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>\n'
            f"  <ModelVariables>\n{chr(10).join(rows)}\n  </ModelVariables>")


def _common_attrs(v: Variable) -> list[str]:
    """Name, value reference, causality, variability and initial: the same in FMI 2 and 3."""
    attrs = [f'name="{v.name}"', f'valueReference="{v.vr}"', f'causality="{v.causality}"',
             f'variability="{v.variability if v.causality == "parameter" else "continuous"}"']
    if v.causality == "output":
        attrs.append('initial="calculated"')
    elif v.causality == "parameter":
        attrs.append('initial="exact"')
    return attrs


def _generation_tool() -> str:
    """``stiffmill <version>``, the version from the installed package's metadata (pyproject.toml's)."""
    return f"stiffmill {metadata.version('stiffmill')}"


def model_description(resource: Resource, fmi: int, token: str, sources: list[str]) -> str:
    """``modelDescription.xml`` for FMI 2.0 or 3.0, from :func:`variables`."""
    vs = variables(resource)
    tool = _esc(_generation_tool())
    name = f"{resource.robot.name} compliance ({resource.compliance.units})"
    desc = ("Joint torques, joint deflections and TCP deviation of the robot under the process force and its "
            "own weight (Diaz Posada et al. 2017, Eq. 3-10), as in stiffmill.core")
    units = "\n".join(f'    <Unit name="{u}"><BaseUnit {" ".join(f"{k}={chr(34)}{v}{chr(34)}" for k, v in b.items())}/></Unit>'
                      for u, b in UNITS.items())
    inputs = [v for v in vs if v.causality == "input"]
    outputs = [v for v in vs if v.causality == "output"]
    if fmi == 2:
        files = "".join(f'<File name="{f}"/>' for f in sources if f.endswith(".c"))
        common = 'canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"'
        rows = []
        for v in vs:
            attrs = _common_attrs(v)
            real = " ".join(([f'unit="{v.unit}"'] if v.unit else []) + ([f'start="{_g(v.start)}"'] if v.start is not None else []))
            rows.append(f'    <ScalarVariable {" ".join(attrs)} description="{_esc(v.description)}"><Real {real}/></ScalarVariable>')
        deps = " ".join(str(vs.index(v) + 1) for v in inputs)
        outs = "\n".join(f'      <Unknown index="{vs.index(v) + 1}" dependencies="{deps}"/>' for v in outputs)
        return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{_esc(name)}" guid="{token}" description="{_esc(desc)}"
  generationTool="{tool}" variableNamingConvention="flat" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="{MODEL_IDENTIFIER}" {common}>
    <SourceFiles>{files}</SourceFiles>
  </ModelExchange>
  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" {common}>
    <SourceFiles>{files}</SourceFiles>
  </CoSimulation>
{_units_variables(units, rows)}  <ModelStructure>
    <Outputs>
{outs}
    </Outputs>
    <InitialUnknowns>
{outs}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
'''
    common3 = 'canGetAndSetFMUState="false" canSerializeFMUState="false" providesDirectionalDerivatives="false"'
    rows = [f'    <Float64 name="time" valueReference="{len(vs)}" causality="independent" variability="continuous" description="simulation time"/>']
    for v in vs:
        attrs = _common_attrs(v)
        if v.unit:
            attrs.append(f'unit="{v.unit}"')
        if v.start is not None:
            attrs.append(f'start="{_g(v.start)}"')
        rows.append(f'    <Float64 {" ".join(attrs)} description="{_esc(v.description)}"/>')
    deps = " ".join(str(v.vr) for v in inputs)
    outs = "\n".join(f'    <Output valueReference="{v.vr}" dependencies="{deps}"/>' for v in outputs)
    init = "\n".join(f'    <InitialUnknown valueReference="{v.vr}" dependencies="{deps}"/>' for v in outputs)
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="{_esc(name)}" instantiationToken="{token}" description="{_esc(desc)}"
  generationTool="{tool}" variableNamingConvention="flat">
  <ModelExchange modelIdentifier="{MODEL_IDENTIFIER}" {common3}/>
  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" {common3}/>
{_units_variables(units, rows)}  <ModelStructure>
{outs}
{init}
  </ModelStructure>
</fmiModelDescription>
'''


def _build_description(fmi: int, sources: list[str]) -> str:
    files = "\n".join(f'      <SourceFile name="{f}"/>' for f in sources if f.endswith(".c"))
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="{"3.0" if fmi == 3 else "2.0"}">
  <BuildConfiguration modelIdentifier="{MODEL_IDENTIFIER}">
    <SourceFileSet language="C99">
{files}
      <PreprocessorDefinition name="_POSIX_C_SOURCE" value="200809L"/>
    </SourceFileSet>
  </BuildConfiguration>
</fmiBuildDescription>
'''


def _missing_files(fmu_dir: Path, fmi: int) -> list[str]:
    wanted = [*C_SOURCES, *(f"include/{h}" for h in FMI_HEADERS[fmi])]
    return [f for f in wanted if not (fmu_dir / f).is_file()]


def find_compiler(cc: str | None = None) -> str:
    """The C compiler to use: ``cc``, $CC, cc or gcc on the PATH."""
    for cand in (cc, os.environ.get("CC"), "cc", "gcc"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    raise FmuBuildError("no C compiler found: install gcc (apt-get install gcc) or set CC")


def build_fmu(resource: Resource, out_path: str | Path, fmi: int = 2, cc: str | None = None) -> Path:
    """Generate, compile and zip the compliance FMU of ``resource``; returns the written .fmu path."""
    if fmi not in (2, 3):
        raise InputError("--fmi", fmi, "must be 2 or 3")
    if resource.counterbalance is not None:
        raise FmuBuildError("the resource has an A2 counterbalance, which the compliance FMU does not model yet; "
                            "build the FMU from a resource without one")
    compiler = find_compiler(cc)
    out = Path(out_path)
    token = _token(resource, fmi)
    glue = f"fmi{fmi}_glue.c"
    sources = ["compliance_model.c", glue, "compliance_model.h", "model_data.h"]
    with resources.as_file(FMU_SOURCES) as fmu_dir, tempfile.TemporaryDirectory(prefix="stiffmill-fmu-") as tmp:
        fmu_dir = Path(fmu_dir)
        missing = _missing_files(fmu_dir, fmi)
        if missing:
            raise FmuBuildError(f"the FMU's C sources or FMI headers are missing from {fmu_dir} ({', '.join(missing)}): "
                                "the stiffmill installation is incomplete; reinstall it")
        src = Path(tmp) / "sources"
        src.mkdir()
        for f in ("compliance_model.c", "compliance_model.h", glue):
            shutil.copy(fmu_dir / f, src / f)
        (src / "model_data.h").write_text(model_data_header(resource, token))
        (src / "buildDescription.xml").write_text(_build_description(fmi, sources))
        platform = "linux64" if fmi == 2 else "x86_64-linux"
        so = Path(tmp) / "binaries" / platform / f"{MODEL_IDENTIFIER}.so"
        so.parent.mkdir(parents=True)
        # -I: the generated and copied sources, then the vendored FMI headers (searched before the system's folders)
        cmd = [compiler, "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Werror=implicit-function-declaration", "-shared",
               "-fPIC", "-O2", "-fvisibility=hidden", "-I", str(src), "-I", str(fmu_dir / "include"),
               str(src / "compliance_model.c"), str(src / glue), "-o", str(so), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise FmuBuildError(f"the C compiler failed ({' '.join(cmd[:2])} ...): {proc.stderr.strip()[:2000]}")
        (Path(tmp) / "modelDescription.xml").write_text(model_description(resource, fmi, token, sources))
        tmp_fmu = out.with_name(out.name + ".part")
        out.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.write(Path(tmp) / "modelDescription.xml", "modelDescription.xml")
            zf.write(so, f"binaries/{platform}/{MODEL_IDENTIFIER}.so")
            for f in sorted(src.iterdir()):
                zf.write(f, f"sources/{f.name}")
        os.replace(tmp_fmu, out)
    return out
