"""The compliance FMU: valid, simulated by fmpy (ME and CS, FMI 2 and 3), equal to core, run by libcosim."""
from __future__ import annotations

import ctypes
import os
import re
import shutil
import subprocess
import sys
import zipfile
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from stiffmill.adapters.fmu_build import build_fmu, find_compiler
from stiffmill.core.compliance import joint_deflections
from stiffmill.core.errors import FmuBuildError
from stiffmill.core.robot import tcp_pose
from stiffmill.core.statics import joint_torques

INPUTS = [f"q{i}" for i in range(1, 7)] + ["Fx", "Fy", "Fz"]
OUTPUTS = [f"tau{i}" for i in range(1, 7)] + [f"dq{i}" for i in range(1, 7)] + ["dx", "dy", "dz", "deviation"]


def core_outputs(resource, q, f):
    """The same quantities from stiffmill.core, vectorised: (N, 16)."""
    tau = joint_torques(resource, q, f)
    dq = joint_deflections(resource.compliance, tau)
    x0 = tcp_pose(resource.robot, resource.tool, q)[..., :3, 3]
    x1 = tcp_pose(resource.robot, resource.tool, q + dq)[..., :3, 3]
    d = x1 - x0
    return np.concatenate([tau, dq, d, np.linalg.norm(d, axis=-1, keepdims=True)], axis=-1)


def need_compiler():
    """Skip without a C compiler ($CC, cc or gcc) -- but fail under CI (CI set), which must not hide a missing one."""
    try:
        find_compiler()
    except FmuBuildError:
        if os.environ.get("CI"):
            pytest.fail("no C compiler (cc or gcc) on this CI machine: the FMU tests cannot run; install gcc")
        pytest.skip("no C compiler on this machine")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory, resource):
    need_compiler()
    d = tmp_path_factory.mktemp("fmu")
    return {2: build_fmu(resource, d / "c2.fmu", 2), 3: build_fmu(resource, d / "c3.fmu", 3)}


@pytest.mark.parametrize("fmi", [2, 3])
def test_fmpy_validate_finds_no_problems(fmus, fmi):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmus[fmi])) == []


def fmutool_check(fmu):
    """``fmutool -input FMU -check``: its exit code and its log as (level, message) pairs."""
    tool = shutil.which("fmutool") or str(Path(sys.executable).with_name("fmutool"))
    if not os.path.exists(tool):
        pytest.skip("fmutool (fmu-manipulation-toolbox) is not installed")
    r = subprocess.run([tool, "-input", str(fmu), "-check"], capture_output=True, text=True, timeout=120)
    log = []
    for line in (r.stdout + r.stderr).splitlines():
        m = re.fullmatch(r"(?:\x1b\[[0-9;]*m)*([A-Z]+)\s*\| (.*?)(?:\x1b\[[0-9;]*m)*", line.strip())
        if m:
            log.append((m.group(1), m.group(2).strip()))
    return r.returncode, log, r.stdout + r.stderr


@pytest.mark.parametrize("fmi", [2, 3])
def test_fmu_manipulation_toolbox_check(fmus, fmi):
    rc, log, text = fmutool_check(fmus[fmi])
    assert rc == 0, text
    assert [m for lvl, m in log if lvl not in ("INFO", "DEBUG")] == [], text  # no warning, error or fatal line
    messages = [m for _, m in log]
    # both verdicts, each as the whole line: the schema check and the semantic check
    assert f"This FMU seems to be compliant with FMI-{fmi}.0." in messages, text
    assert f"No semantic error against the FMI-{fmi} standard." in messages, text


def test_fmu_manipulation_toolbox_check_finds_a_semantic_error(fmus, tmp_path):
    """The check above can fail: the same FMU with two variables of one name is reported."""
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(fmus[2]) as zin, zipfile.ZipFile(bad, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                data = data.decode().replace('name="tau2"', 'name="tau1"').encode()
            zout.writestr(item, data)
    rc, log, text = fmutool_check(bad)
    assert rc != 0, text
    assert ("ERROR", "1 semantic error(s) against the FMI-2 standard.") in log, text
    assert any(lvl == "ERROR" and "'tau1'" in m for lvl, m in log), text
    assert "No semantic error against the FMI-2 standard." not in [m for _, m in log], text


def _input_table(resource, rng, n=8, seg=0.1):
    kin = resource.robot.kinematics
    q = rng.uniform(kin.lower * 0.9, kin.upper * 0.9, size=(n, 6))
    f = rng.normal(0, 200, size=(n, 3))
    rows = []
    for i in range(n):  # piecewise-constant segments
        rows.append((i * seg, *q[i], *f[i]))
        rows.append(((i + 1) * seg - 1e-9, *q[i], *f[i]))
    dtype = [("time", float)] + [(n_, float) for n_ in INPUTS]
    return np.array(rows, dtype=dtype), q, f, seg


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("kind", ["ModelExchange", "CoSimulation"])
def test_fmpy_simulates_both_interfaces_with_an_input_table(fmus, resource, rng, fmi, kind):
    from fmpy import simulate_fmu

    table, q, f, seg = _input_table(resource, rng)
    res = simulate_fmu(str(fmus[fmi]), fmi_type=kind, start_time=0.0, stop_time=len(q) * seg, step_size=0.01,
                       output_interval=0.01, input=table, output=OUTPUTS)
    ref = core_outputs(resource, q, f)
    # compare in the middle of each segment, where inputs have been constant for several steps
    for i in range(len(q)):
        t = (i + 0.5) * seg
        row = res[np.argmin(np.abs(res["time"] - t))]
        got = np.array([row[n] for n in OUTPUTS])
        np.testing.assert_allclose(got, ref[i], rtol=1e-9, atol=1e-14)


def _slave(fmu_path, fmi, logs):
    from fmpy import extract, read_model_description

    md = read_model_description(str(fmu_path))
    unzip = extract(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    if fmi == 2:
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy.fmi1 import calloc, free
        from fmpy.logging import addLoggerProxy

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: logs.append((status, msg.decode())))
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(cb))
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
        s.instantiate(callbacks=cb)
        s._keep = cb
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        return s, vr, s.setReal, s.getReal
    from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback

    cbk = fmi3LogMessageCallback(lambda env, status, cat, msg: logs.append((status, msg.decode())))
    s = FMU3Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
    s.instantiate(logMessage=cbk)
    s._keep = cbk
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    return s, vr, s.setFloat64, s.getFloat64


@pytest.mark.parametrize("fmi", [2, 3])
def test_outputs_equal_core_on_1000_random_states(fmus, resource, rng, fmi):
    logs = []
    s, vr, set_, get = _slave(fmus[fmi], fmi, logs)
    kin = resource.robot.kinematics
    q = rng.uniform(kin.lower, kin.upper, size=(1000, 6))
    f = rng.normal(0.0, 500.0, size=(1000, 3))
    ins = [vr[n] for n in INPUTS]
    outs = [vr[n] for n in OUTPUTS]
    got = np.empty((1000, 16))
    for i in range(1000):
        set_(ins, list(q[i]) + list(f[i]))
        got[i] = get(outs)
    np.testing.assert_allclose(got, core_outputs(resource, q, f), rtol=1e-9, atol=1e-14)
    # the compliance coefficients are tunable parameters: the FMU follows them
    from dataclasses import replace

    set_([vr["S_h_4"]], [0.0])
    set_(ins, list(q[0]) + list(f[0]))
    coeffs = resource.compliance.coefficients.copy()
    coeffs[3, 7] = 0.0
    changed = replace(resource, compliance=replace(resource.compliance, coefficients=coeffs))
    np.testing.assert_allclose(get(outs), core_outputs(changed, q[:1], f[:1])[0], rtol=1e-9, atol=1e-14)
    s.terminate()
    s.freeInstance()


@pytest.mark.parametrize("units", ["N.m/rad", "N.mm/rad", "N.m/deg"])
def test_every_compliance_reading_is_carried_by_the_fmu(resource, rng, tmp_path, units):
    """Both scales are fixed parameters of the FMU: an FMU built for another reading equals core in it."""
    from dataclasses import replace

    need_compiler()
    other = replace(resource, compliance=resource.compliance.with_units(units))
    fmu = build_fmu(other, tmp_path / "c.fmu", 2)
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    starts = {v.name: float(v.start) for v in md.modelVariables if v.name in ("torque_scale", "deflection_scale")}
    assert starts == {"torque_scale": other.compliance.torque_scale, "deflection_scale": other.compliance.deflection_scale}
    assert all(v.variability == "fixed" for v in md.modelVariables if v.name in starts)
    logs = []
    s, vr, set_, get = _slave(fmu, 2, logs)
    kin = resource.robot.kinematics
    q = rng.uniform(kin.lower, kin.upper, size=(50, 6))
    f = rng.normal(0.0, 500.0, size=(50, 3))
    got = np.empty((50, 16))
    for i in range(50):
        set_([vr[n] for n in INPUTS], list(q[i]) + list(f[i]))
        got[i] = get([vr[n] for n in OUTPUTS])
    np.testing.assert_allclose(got, core_outputs(other, q, f), rtol=1e-9, atol=1e-14)
    assert not np.allclose(got[:, 6:12], core_outputs(resource, q, f)[:, 6:12])  # the reading matters
    s.terminate()
    s.freeInstance()


@pytest.mark.parametrize("fmi", [2, 3])
def test_bad_inputs_give_a_status_and_a_message_not_a_crash(fmus, fmi):
    from fmpy.fmi1 import FMICallException

    logs = []
    s, vr, set_, get = _slave(fmus[fmi], fmi, logs)
    ins = [vr[n] for n in INPUTS]
    outs = [vr[n] for n in OUTPUTS]
    set_(ins, [0.0, -1.0, 1.0, 0.0, 0.5, 0.0, 0.0, 0.0, float("nan")])
    with pytest.raises(FMICallException) as exc:
        get(outs)
    assert exc.value.status == 3  # fmi2Error / fmi3Error
    assert any("Fz = nan is not finite" in m for _, m in logs)
    # a joint beyond its limit still gives outputs, with a warning
    logs.clear()
    set_(ins, [0.0, 0.5, 1.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0])  # A2 = +0.5 rad, beyond its upper limit -5 deg
    values = get(outs)  # fmpy lets warnings pass
    assert np.all(np.isfinite(values))
    assert any(st == 1 and "q2 = 0.5 rad is outside the joint range" in m for st, m in logs)
    # and the instance still works
    set_(ins, [0.0, -1.0, 1.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    assert np.all(np.isfinite(get(outs)))
    s.terminate()
    s.freeInstance()


def test_libcosim_loads_and_runs_the_fmi2_fmu(fmus, resource):
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    step = int(1e7)  # 10 ms, in ns
    ex = CosimExecution.from_step_size(step_size=step)
    idx = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=str(fmus[2]), instance_name="robot"))
    assert idx >= 0 and ex.num_slaves() == 1
    obs = CosimObserver.create_last_value()
    ex.add_observer(observer=obs)
    override = CosimManipulator.create_override()
    ex.add_manipulator(manipulator=override)
    names = {(v.name.decode() if isinstance(v.name, bytes) else v.name): v.reference for v in ex.slave_variables(idx)}
    assert set(INPUTS + OUTPUTS) <= set(names)
    q = np.array([0.2, -1.2, 1.4, 0.3, 0.9, -0.4])
    for i, x in enumerate(q):
        ex.real_initial_value(idx, names[f"q{i + 1}"], float(x))
    ex.real_initial_value(idx, names["Fx"], -142.5)
    assert ex.status().current_time == 0
    assert ex.step(5)
    assert ex.status().current_time == 5 * step  # the co-simulation advanced, five steps of 10 ms
    got = obs.last_real_values(idx, [names[n] for n in OUTPUTS])
    np.testing.assert_allclose(got, core_outputs(resource, q, np.array([-142.5, 0, 0])), rtol=1e-9, atol=1e-14)
    # inputs changed while it runs: the next steps' outputs follow them
    q2 = np.array([-0.3, -1.0, 1.1, -0.5, 0.6, 0.8])
    f2 = np.array([30.0, -80.0, 250.0])
    assert override.slave_real_values(idx, [names[n] for n in INPUTS], list(q2) + list(f2))
    assert ex.step(3)
    assert ex.status().current_time == 8 * step
    got2 = obs.last_real_values(idx, [names[n] for n in OUTPUTS])
    np.testing.assert_allclose(got2, core_outputs(resource, q2, f2), rtol=1e-9, atol=1e-14)
    assert not np.allclose(got2, got)


@pytest.mark.parametrize("fmi", [2, 3])
def test_it_compiles_against_the_vendored_fmi_headers(resource, tmp_path, monkeypatch, fmi):
    """-I points at stiffmill.fmu's include/ (the official headers, licence intact), not at another package's."""
    import stiffmill.adapters.fmu_build as fb

    need_compiler()
    include = Path(str(fb.FMU_SOURCES)) / "include"
    for h in fb.FMI_HEADERS[fmi]:
        text = (include / h).read_text()
        assert 'Modelica Association Project "FMI"' in text and "2-Clause BSD License" in text, h
    calls = []
    real_run = subprocess.run
    monkeypatch.setattr(fb.subprocess, "run", lambda cmd, **kw: calls.append(cmd) or real_run(cmd, **kw))
    build_fmu(resource, tmp_path / "c.fmu", fmi)
    (cmd,) = calls
    dirs = [cmd[i + 1] for i, a in enumerate(cmd) if a == "-I"]
    assert len(dirs) == 2 and Path(dirs[1]) == include, cmd
    assert not any("fmpy" in a for a in cmd), cmd


def test_no_compiler_is_a_clear_error(resource, tmp_path, monkeypatch):
    import stiffmill.adapters.fmu_build as fb

    monkeypatch.setattr(fb.shutil, "which", lambda name: None)
    with pytest.raises(FmuBuildError, match="no C compiler"):
        build_fmu(resource, tmp_path / "x.fmu")
    assert not (tmp_path / "x.fmu").exists()


def test_cli_writes_the_fmu(tmp_path):
    project = Path(__file__).resolve().parents[2] / "examples" / "square" / "square.aml"
    out = tmp_path / "kr270.fmu"
    r = subprocess.run([sys.executable, "-m", "stiffmill.plugin.cli", "fmu", str(project), "-o", str(out), "--fmi", "3"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    with zipfile.ZipFile(out) as zf:
        names = zf.namelist()
        md = zf.read("modelDescription.xml").decode()
    assert "binaries/x86_64-linux/stiffmill_compliance.so" in names and "sources/buildDescription.xml" in names
    # the sources are what an importer needs to rebuild it (against its own FMI headers), nothing else
    assert sorted(n for n in names if n.startswith("sources/")) == [
        "sources/buildDescription.xml", "sources/compliance_model.c", "sources/compliance_model.h",
        "sources/fmi3_glue.c", "sources/model_data.h"]
    assert f'generationTool="stiffmill {metadata.version("stiffmill")}"' in md


@pytest.mark.parametrize("fmi, platform", [(2, "linux64"), (3, "x86_64-linux")])
def test_only_fmi_symbols_are_exported_and_the_token_is_stable(fmus, resource, tmp_path, fmi, platform):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) is not installed")
    with zipfile.ZipFile(fmus[fmi]) as zf:
        so = tmp_path / "m.so"
        so.write_bytes(zf.read(f"binaries/{platform}/stiffmill_compliance.so"))
        md = zf.read("modelDescription.xml").decode()
    r = subprocess.run([nm, "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True)
    names = [line.split()[-1] for line in r.stdout.splitlines() if line.strip()]
    assert names and all(n.startswith(f"fmi{fmi}") for n in names), [n for n in names if not n.startswith("fmi")]
    # the same model gives the same identity; another model another one
    again = build_fmu(resource, tmp_path / "again.fmu", fmi)
    with zipfile.ZipFile(again) as zf:
        assert zf.read("modelDescription.xml").decode() == md
    from dataclasses import replace

    other = replace(resource, tool=replace(resource.tool, mass_kg=41.0))
    with zipfile.ZipFile(build_fmu(other, tmp_path / "other.fmu", fmi)) as zf:
        key = "guid=" if fmi == 2 else "instantiationToken="
        token = lambda text: text.split(key, 1)[1].split('"')[1]  # noqa: E731
        assert token(zf.read("modelDescription.xml").decode()) != token(md)
