"""The one project loader of the command line and the service: zip limits, paths, and clean errors."""
from __future__ import annotations

import io
import re
import shutil
import struct
import tempfile
import zipfile
from pathlib import Path

import pytest

from stiffmill.core.errors import InputError
from stiffmill.plugin import projects
from stiffmill.plugin.projects import ENCODING_JSON, ENCODING_ZIP, ProjectLimits, extract_zip, load_project, zip_project

REPO = Path(__file__).resolve().parents[2]
PROJECT = REPO / "examples" / "square" / "square.aml"
SMALL = ProjectLimits(max_bytes=1 << 20, max_members=4, max_entries=8, max_unzipped_bytes=1 << 20)


def _zip(members: dict, method=zipfile.ZIP_DEFLATED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", method) as zf:
        for name, data in members.items():
            zf.writestr(zipfile.ZipInfo(name), data, compress_type=method)
    return buf.getvalue()


def _understate(data: bytes, name: bytes, size: int) -> bytes:
    """The zip with the uncompressed size of member ``name`` set to ``size`` in its local and central headers."""
    b = bytearray(data)
    i = b.find(b"PK\x03\x04")
    while i >= 0:
        n = struct.unpack_from("<H", b, i + 26)[0]
        if bytes(b[i + 30:i + 30 + n]) == name:
            struct.pack_into("<I", b, i + 22, size)
        i = b.find(b"PK\x03\x04", i + 4)
    j = b.find(b"PK\x01\x02")
    while j >= 0:
        n = struct.unpack_from("<H", b, j + 28)[0]
        if bytes(b[j + 46:j + 46 + n]) == name:
            struct.pack_into("<I", b, j + 24, size)
        j = b.find(b"PK\x01\x02", j + 4)
    return bytes(b)


def test_a_member_whose_header_understates_its_size_stops_at_the_limit(tmp_path, monkeypatch):
    real = 8 << 20  # 8 MiB of zeros, deflated to a few kB, under a header that says 100 bytes
    data = _understate(_zip({"a.aml": b"<x/>", "big.stl": bytes(real)}), b"big.stl", 100)
    assert zipfile.ZipFile(io.BytesIO(data)).getinfo("big.stl").file_size == 100
    read = []
    original = zipfile.ZipExtFile.read

    def counting(self, n=-1):
        out = original(self, n)
        read.append(len(out))
        return out

    monkeypatch.setattr(zipfile.ZipExtFile, "read", counting)
    with pytest.raises(InputError, match=r"'big.stl' unpacks to more than the 1048576 bytes .*header says 100"):
        extract_zip(data, tmp_path, SMALL)
    assert sum(read) <= SMALL.max_unzipped_bytes + 1 + 4  # stopped at the limit (+ the 4 bytes of a.aml)
    assert (tmp_path / "big.stl").stat().st_size <= SMALL.max_unzipped_bytes
    # under the default limits the same member unpacks whole, and its size is not the header's: a clean error,
    # no BadZipFile
    with pytest.raises(InputError, match=r"'big.stl' unpacks to 8388608 bytes, not the 100 its header says"):
        load_project(data, ENCODING_ZIP)


def test_too_many_members_or_entries_are_refused(tmp_path):
    with pytest.raises(InputError, match="holds 5 files, more than 4"):
        extract_zip(_zip({f"f{i}.stl": b"x" for i in range(5)}), tmp_path, SMALL)
    dirs = _zip({f"d{i}/": b"" for i in range(9)})
    with pytest.raises(InputError, match="holds 9 entries, more than 8"):
        extract_zip(dirs, tmp_path, SMALL)
    with pytest.raises(InputError, match="holds 65 files, more than 64"):
        load_project(_zip({f"f{i}.stl": b"x" for i in range(65)}), ENCODING_ZIP)
    assert list(tmp_path.iterdir()) == []  # refused before anything was written


@pytest.mark.parametrize("name", ["../evil.txt", "/abs/evil.txt", "a/../../evil.txt", "..\\evil.txt",
                                  "C:/evil.txt", "ok/../../evil.txt"])
def test_member_paths_cannot_leave_the_project(tmp_path, name):
    inside = tmp_path / "project"
    inside.mkdir()
    data = _zip({"fine.aml": b"<x/>", name: b"pwned"})
    with pytest.raises(InputError, match="points outside the project"):
        extract_zip(data, inside)
    assert [p for p in tmp_path.rglob("*evil*")] == []
    assert list(inside.iterdir()) == []  # all names are checked before the first member is written


def test_an_oversize_file_is_refused_before_it_is_read(tmp_path, monkeypatch):
    big = tmp_path / "big.amlx"
    with open(big, "wb") as f:  # sparse: 64 MiB + 1 byte without writing them
        f.truncate(projects.DEFAULT_LIMITS.max_bytes + 1)

    def no(*a, **k):
        raise AssertionError("the file was opened before its size was checked")

    monkeypatch.setattr(projects, "open", no, raising=False)
    monkeypatch.setattr(zipfile, "ZipFile", no)
    monkeypatch.setattr(Path, "read_bytes", no)
    monkeypatch.setattr(Path, "open", no)
    for suffix in (".amlx", ".zip", ".json", ".aml"):
        p = big.with_suffix(suffix)
        if p != big:
            big.rename(p)
            big = p
        with pytest.raises(InputError, match=r"is 67108865 bytes, over the 67108864 byte limit") as exc:
            load_project(big)
        assert "\n" not in str(exc.value)


def test_a_corrupt_zip_is_an_input_error(tmp_path):
    good = zip_project(PROJECT)
    # a byte flipped inside a deflated member: the decompressor fails or the CRC does not match
    i = good.index(b"square_workpiece.stl") + len(b"square_workpiece.stl") + 40
    broken = good[:i] + bytes([good[i] ^ 0xFF]) + good[i + 1:]
    with pytest.raises(InputError, match="corrupt zip archive|CRC mismatch|unpacks to"):
        load_project(broken, ENCODING_ZIP)
    stored = _zip({"a.aml": b"<x/>" * 10}, zipfile.ZIP_STORED)
    j = stored.index(b"<x/>") + 3
    with pytest.raises(InputError, match="'a.aml' is corrupt \\(CRC mismatch\\)"):
        load_project(stored[:j] + b"!" + stored[j + 1:], ENCODING_ZIP)
    with pytest.raises(InputError, match="is not a zip archive"):
        load_project(good[: len(good) // 2], ENCODING_ZIP)  # cut short: no central directory
    f = tmp_path / "cut.zip"
    f.write_bytes(good[:-30])
    with pytest.raises(InputError, match=f"^{re.escape(str(f))}: is not a zip archive"):
        load_project(f)


def test_messages_name_the_project_not_the_folder_it_was_unpacked_in(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(PROJECT.parent, src)
    (src / "square_workpiece.stl").unlink()
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.write(src / "square.aml", "square.aml")
        zf.write(src / "square_process.xml", "square_process.xml")
        zf.write(src / "square_robot.urdf", "square_robot.urdf")
    work = tmp_path / "work"
    with pytest.raises(InputError) as exc:
        load_project(buf.getvalue(), ENCODING_ZIP, workdir=work)
    msg = str(exc.value)
    assert msg.startswith("square.aml:") and "square_workpiece.stl, which does not exist" in msg
    assert str(work) not in msg and tempfile.gettempdir() not in msg
    amlx = tmp_path / "p.amlx"
    amlx.write_bytes(buf.getvalue())
    with pytest.raises(InputError) as exc:
        load_project(amlx)
    assert str(exc.value).startswith(f"{amlx}/square.aml:") and "stiffmill-project-" not in str(exc.value)


def test_one_loader_reads_the_three_kinds_alike():
    from stiffmill.aml.ppr import import_aml

    imp = import_aml(PROJECT)
    zipped = load_project(zip_project(PROJECT), ENCODING_ZIP)
    direct = load_project(PROJECT)
    assert zipped.configuration == direct.configuration == imp.configuration == 2
    assert zipped.product.k_max == direct.product.k_max == imp.task.product.k_max
    assert zipped.process.force_product_n.tolist() == imp.task.process.force_product_n.tolist()
    task = load_project(REPO / "examples" / "square" / "task.json")
    assert task.product.k_max == imp.task.product.k_max


def test_a_json_task_sent_as_bytes_reads_as_the_file_does(tmp_path):
    """Over the service, a JSON task's errors keep their lines and its unknown keys their warnings."""
    import json

    text = (REPO / "examples" / "square" / "task.json").read_text()
    doc = json.loads(text)
    doc["process"]["feed_rate_mm_s"] = -5
    doc["process"]["spindle_rpm"] = 1000
    bad = json.dumps(doc, indent=2)
    line = next(i for i, ln in enumerate(bad.splitlines(), 1) if '"feed_rate_mm_s"' in ln)
    f = tmp_path / "t.json"
    f.write_text(bad)
    with pytest.raises(InputError) as local:
        load_project(f)
    with pytest.raises(InputError) as remote:
        load_project(bad.encode(), ENCODING_JSON)
    assert str(local.value).startswith(f"{f}:{line}: process.feed_rate_mm_s = -5")
    assert str(remote.value) == str(local.value).replace(str(f), "payload")
    with pytest.raises(InputError, match=r"payload:1: is not valid JSON at column 2"):
        load_project(b"{,}", ENCODING_JSON)
    with pytest.raises(InputError, match="payload: is not UTF-8 text"):
        load_project(b'{"a": "\xff"}', ENCODING_JSON)
    doc["process"]["feed_rate_mm_s"] = 5
    warnings: list = []
    load_project(json.dumps(doc).encode(), ENCODING_JSON, warnings=warnings)
    assert warnings == ["payload:1: process.spindle_rpm: unknown key, ignored"]


# a small G-code program (tests/data/rect.nc): mm, the tool pointing down, two passes
GCODE = (Path(__file__).resolve().parents[1] / "data" / "rect.nc").read_text()
PROCESS = {"schema": "stiffmill.process/1", "depth_of_cut_mm": 1.0, "teeth": 4, "tool_diameter_mm": 8.0,
           "part_frame": {"xyz_mm": [1250, -20, 100], "abc_deg": [0, 0, 0]}}


def _toolpath_options(**kw):
    from stiffmill.adapters.toolpath_task import ToolpathOptions

    return ToolpathOptions(**{"part_frame_mm_deg": (1250.0, -20.0, 100.0, 0.0, 0.0, 0.0), "depth_of_cut_mm": 1.0,
                              "teeth": 4, "tool_diameter_mm": 8.0, **kw})


def test_the_toolpath_encodings_are_the_readers():
    from stiffmill.adapters.toolpaths import TOOLPATH_MIME

    assert projects.TOOLPATH_ENCODINGS == TOOLPATH_MIME
    for enc in TOOLPATH_MIME:
        assert projects.project_kind("", enc) == projects.project_kind("", enc.upper() + "; charset=utf-8") == "toolpath"
    with pytest.raises(InputError, match="unknown encoding 'text/plain'; use .*text/x-gcode or text/csv"):
        projects.project_kind("", "text/plain")


def test_a_toolpath_sent_as_bytes_reads_as_the_file_does(tmp_path):
    import numpy as np

    f = tmp_path / "rect.nc"
    f.write_text(GCODE)
    options = _toolpath_options()
    local_warnings: list = []
    remote_warnings: list = []
    local = load_project(f, warnings=local_warnings, toolpath_options=options)
    remote = load_project(GCODE.encode(), "text/x-gcode", warnings=remote_warnings, toolpath_options=options)
    assert (local.name, remote.name) == ("rect", "payload")
    assert remote.product.k_max == local.product.k_max
    np.testing.assert_array_equal(remote.product.frame(np.linspace(0, local.product.k_max, 7)),
                                  local.product.frame(np.linspace(0, local.product.k_max, 7)))
    assert remote_warnings == [w.replace("rect.nc", "payload.nc") for w in local_warnings]
    # a bad line: the same message, naming payload.nc and the line
    bad = GCODE.replace("G1 X60 Y40", "G1 X60 Y40 Q@")
    line = bad.splitlines().index("G1 X60 Y40 Q@") + 1
    f.write_text(bad)
    with pytest.raises(InputError) as at_home:
        load_project(f, toolpath_options=options)
    with pytest.raises(InputError) as sent:
        load_project(bad.encode(), "text/x-gcode", toolpath_options=options)
    assert str(sent.value).startswith(f"payload.nc:{line} = G1 X60 Y40 Q@: ")
    assert str(sent.value) == str(at_home.value).replace("rect.nc", "payload.nc")
    with pytest.raises(InputError, match=r"^payload.nc: is not UTF-8 text \(byte 3\)"):
        load_project(b"G0 \xff X0", "text/x-gcode", toolpath_options=options)
    with pytest.raises(InputError, match=r"^payload.cl: is not UTF-8"):
        load_project(b"\xfe", "text/x-apt", toolpath_options=options)
    # no options: the depth of cut and the teeth are missing, named as a request's options
    with pytest.raises(InputError, match=r"^options.process.depth_of_cut_mm, options.process.teeth, "
                                         r"options.process.tool_diameter_mm: payload.nc does not state them .*"
                                         r"give them in options.process$"):
        load_project(GCODE.encode(), "text/x-gcode")


def test_a_missing_or_contradicted_unit_names_the_option_of_each_face(tmp_path):
    """The readers' unit messages name how this face's user gives the unit: ``--units`` for a file read
    for the command line, ``options.process.units`` for a payload, never the Python argument."""
    no_unit = GCODE.replace("G21", "")
    assert "G20" not in no_unit and no_unit != GCODE
    f = tmp_path / "rect.nc"
    f.write_text(no_unit)
    options = _toolpath_options()
    with pytest.raises(InputError, match=r"no G20 \(inch\) or G21 \(mm\).*give the unit with --units \(mm or inch\)$"):
        load_project(f, toolpath_options=options)
    with pytest.raises(InputError, match=r"give the unit with options\.process\.units \(mm or inch\)$"):
        load_project(no_unit.encode(), "text/x-gcode", toolpath_options=options)
    warnings: list = []
    load_project(no_unit.encode(), "text/x-gcode", warnings=warnings, toolpath_options=_toolpath_options(units="mm"))
    assert "units: mm (from options.process.units; payload.nc has no G20/G21)" in warnings
    f.write_text(GCODE)
    with pytest.raises(InputError, match=r"the program is in mm, but --units gives 'inch'"):
        load_project(f, toolpath_options=_toolpath_options(units="inch"))


def test_a_request_process_reads_back_to_the_same_toolpath_options():
    from stiffmill.adapters.toolpath_task import ToolpathOptions

    for options in (_toolpath_options(), _toolpath_options(width_of_cut_mm=3.0, material="EN AW-7075", units="inch",
                                                           spindle_rpm=12000.0, compliance_units="N.m/rad",
                                                           configuration=3, rapid_mm_s=100.0)):
        doc = projects.process_document(options)
        assert doc["schema"] == "stiffmill.process/1"
        assert projects.request_toolpath_options(json_roundtrip(doc)) == options
    assert projects.request_toolpath_options(None) == ToolpathOptions()
    no_schema = {k: v for k, v in PROCESS.items() if k != "schema"}  # its place says what it is
    assert projects.request_toolpath_options(no_schema) == _toolpath_options()


def json_roundtrip(doc):
    import json

    return json.loads(json.dumps(doc))


def test_a_request_process_names_its_keys(tmp_path):
    read = projects.request_toolpath_options
    with pytest.raises(InputError, match=r"^options.process.depth_of_cut_mm = 2000: outside the plausible range"):
        read(dict(PROCESS, depth_of_cut_mm=2000))
    with pytest.raises(InputError, match=r"^options.process.part_frame.xyz_mm = \[1\]: must be a list of 3"):
        read(dict(PROCESS, part_frame={"xyz_mm": [1]}))
    with pytest.raises(InputError, match=r"^options.process.schema = 'stiffmill.task/1': must be"):
        read(dict(PROCESS, schema="stiffmill.task/1"))
    with pytest.raises(InputError, match=r"^options.process.teeth = 2.5: must be a whole number"):
        read(dict(PROCESS, teeth=2.5))
    warnings: list = []
    read(dict(PROCESS, depht_of_cut_mm=3), warnings)
    assert warnings and warnings[0].startswith("options.process.depht_of_cut_mm: unknown key")
    # the service's robots only: no folder of the server is looked at
    robot = tmp_path / "robot"
    shutil.copytree(REPO / "adapters" / "robots" / "kuka_kr270_r2700_ultra", robot)
    with pytest.raises(InputError, match=r"^options.process.robot = '.*': is no robot of this service"):
        read(dict(PROCESS, robot=str(robot)))
    with pytest.raises(InputError, match=r"is not a bundled robot: the planner service plans with its bundled robots"):
        projects.process_document(_toolpath_options(robot=str(robot)))


def test_pack_project_sends_a_toolpath_as_utf8_text_with_its_mime_type(tmp_path):
    nc = tmp_path / "rect.nc"
    nc.write_text(GCODE)
    assert projects.pack_project(nc) == (GCODE.encode(), "text/x-gcode")
    assert projects.pack_project(nc, toolpath_options=_toolpath_options()) == (GCODE.encode(), "text/x-gcode")
    latin = tmp_path / "latin.nc"  # read as latin-1 (as `stiffmill plan` reads it), sent as UTF-8
    latin.write_bytes(GCODE.replace("(RECT FINISH)", "(RECT FINISH \xb5)").encode("latin-1"))
    payload, encoding = projects.pack_project(latin)
    assert payload.decode("utf-8") == GCODE.replace("(RECT FINISH)", "(RECT FINISH \xb5)")
    csv = tmp_path / "pts.csv"
    csv.write_text("x_mm,y_mm,z_mm,feed_mm_min\n0,0,-1,600\n10,0,-1,600\n")
    assert projects.pack_project(csv)[1] == "text/csv"
    cl = REPO / "examples" / "toolpath" / "contour_pocket.cl"
    assert projects.pack_project(cl) == (cl.read_bytes(), "text/x-apt")
    # a broken toolpath, or one whose options are missing, fails here with the message of `stiffmill plan`
    bad = tmp_path / "bad.nc"
    bad.write_text(GCODE.replace("G1 X60 Y40", "G1 X60 Y40 Q@"))
    for options in (None, _toolpath_options()):
        with pytest.raises(InputError) as packed:
            projects.pack_project(bad, toolpath_options=options)
        with pytest.raises(InputError) as loaded:
            load_project(bad, toolpath_options=_toolpath_options())
        assert str(packed.value) == str(loaded.value) and str(packed.value).startswith("bad.nc:9 = ")
    with pytest.raises(InputError, match="--depth-mm, --teeth, --tool-diameter-mm: rect.nc does not state them"):
        projects.pack_project(nc, toolpath_options=_toolpath_options(depth_of_cut_mm=None, teeth=None,
                                                                      tool_diameter_mm=None))
