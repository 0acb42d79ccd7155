"""The quick paths of the APT reader give what the record-by-record path gives, bit for bit.

Long runs of GOTOs are read at once (numbers parsed in C, moves fed to the segment builder as arrays);
short runs, and runs with a bad record, go record by record. Here every program is read both ways (the
threshold ``_MIN_RUN`` set to 1 and to "never") and the results must be identical: the same segments'
arrays byte for byte, the same warnings, or the same InputError.
"""
from __future__ import annotations

import math
import random
from pathlib import Path

import numpy as np
import pytest

from stiffmill.adapters.toolpaths import apt as apt_module
from stiffmill.adapters.toolpaths.apt import read_apt
from stiffmill.core.errors import InputError

REAL_CL = Path(__file__).resolve().parents[3] / "shared" / "toolpaths" / "apt_project2_inch.cl"
NEVER = 10**9


def outcome(text: str, **kw):
    """What read_apt makes of ``text``: the toolpath's content (arrays as bytes) or the error."""
    try:
        tp = read_apt(text, source="e.cl", **kw)
    except InputError as e:
        return ("error", e.field, repr(e.value), e.problem)
    segs = [(s.operation, s.tool, s.spindle_rpm, s.spindle_direction,
             *((a.dtype.str, a.shape, a.tobytes()) for a in (s.points_m, s.tool_dirs, s.feed_m_s, s.lines)))
            for s in tp.segments]
    return ("ok", tp.length_unit, tp.warnings, segs)


def both_ways(monkeypatch, text: str, **kw):
    monkeypatch.setattr(apt_module, "_MIN_RUN", NEVER)
    one_by_one = outcome(text, **kw)
    monkeypatch.setattr(apt_module, "_MIN_RUN", 1)
    return one_by_one, outcome(text, **kw)


def long_program(rng: random.Random) -> str:
    """Runs of GOTOs with zero-length, axial and nearly axial moves, tool vectors, an MSYS, now and then a bad
    record, a comment, a record that changes nothing."""
    out = [rng.choice(["UNITS/MM", "UNITS/INCH"])]
    if rng.random() < 0.9:  # else: no feed (an error at the first cut)
        out.append("FEDRAT/100")
    if rng.random() < 0.4:
        out.append(rng.choice(["MSYS/1,2,3,1,0,0,0,1,0", "MSYS/0.5,-1,2,0.6,0.8,0,-0.8,0.6,0",
                               "MSYS/0,0,0,0,1,0,0,0,1"]))
    x = y = z = 0.0
    vec = (0.0, 0.0, 1.0)
    bad = ["GOTO/1,2", "GOTO/1,a,3", "GOTO/1,2,3,", "GOTO/nan,0,0", "GOTO/1e308,1e308,1e308",
           "GOTO/1,2,3,0,0,0", "GOTO/1,2,3,0,0,1e-10", "GOTO/1_0,2,3", "GOTO/ 1, 2 ,3", "GOTO/1,\udc80,2"]
    for _ in range(rng.randrange(1, 5)):
        out.append(rng.choice(["RAPID", "TOOL PATH/OPA,TOOL,T1", "END-OF-PATH", "FEDRAT/80", "PAINT/COLOR,3",
                               "SPINDL/RPM,900,CCLW", "FROM/0,0,20,0,0,1"]))
        for _ in range(rng.randrange(1, 80)):
            k = rng.random()
            if k < 0.05:
                pass  # zero length
            elif k < 0.08:
                x += rng.choice([1e-10, 5e-10, 2e-9]) / 25.4  # about the 1 nm limit
            elif k < 0.15:
                d = rng.uniform(-3, 3)  # along the tool vector: a plunge or retract
                x, y, z = x + d * vec[0], y + d * vec[1], z + d * vec[2]
            else:
                x, y, z = (round(c + rng.uniform(-5, 5), rng.choice([1, 4, 7, 12])) for c in (x, y, z))
            if rng.random() < 0.3:
                v = [rng.choice([0.0, 1.0, -1.0, rng.uniform(-1, 1), 1e-5]) for _ in range(3)]
                v = v if any(v) else [0.0, 0.0, 1.0]
                vec = tuple(c / math.sqrt(sum(c * c for c in v)) for c in v)
                out.append(f"GOTO/{x!r},{y!r},{z!r},{v[0]!r},{v[1]!r},{v[2]!r}")
            else:
                out.append(f"GOTO/{x!r},{y!r},{z!r}")
            if rng.random() < 0.02:
                out[-1] += rng.choice([" $$ 1,2,3", "$$x", "  "])
            if rng.random() < 0.004:
                out[-1] = rng.choice(bad)
            if rng.random() < 0.01:
                out.append(rng.choice(["PAINT/COLOR,31", "PPRINT/HI $$ c", "", "$$ comment"]))
    return "\n".join(out)


@pytest.mark.parametrize("seed", range(60))
def test_runs_at_once_same_as_one_by_one(monkeypatch, seed):
    text = long_program(random.Random(seed))
    one_by_one, at_once = both_ways(monkeypatch, text)
    assert at_once == one_by_one


@pytest.mark.parametrize("bad", ["GOTO/1,2", "GOTO/1,2,3,4", "GOTO/1,a,3", "GOTO/inf,0,0", "GOTO/1,2,3,0,0,0",
                                 "GOTO/1,2,3,", "GOTO/1e308,1e308,1e308", "FEDRAT/0"])
def test_the_first_bad_record_in_a_run_is_the_error(monkeypatch, bad):
    gotos = [f"GOTO/{k},{k % 3},0" for k in range(40)]
    text = "\n".join(["UNITS/MM", "FEDRAT/100", *gotos[:25], bad, *gotos[25:]])
    one_by_one, at_once = both_ways(monkeypatch, text)
    assert at_once == one_by_one and one_by_one[0] == "error" and one_by_one[1] == "e.cl:28"


def test_a_run_before_any_feed_is_the_same_error(monkeypatch):
    # lines 2-9: the start, zero-length moves and plunges (no feed needed); line 10 the first cut
    text = "\n".join(["UNITS/MM", "GOTO/0,0,0", "GOTO/0,0,0", *(f"GOTO/0,0,{-k}" for k in range(5)),
                      *(f"GOTO/{k},0,-5" for k in range(30))])
    one_by_one, at_once = both_ways(monkeypatch, text)
    assert at_once == one_by_one
    assert one_by_one[1:] == ("e.cl:10", "GOTO/1,0,-5", "a cutting move before any FEDRAT")


@pytest.mark.skipif(not REAL_CL.exists(), reason=f"the shared sample {REAL_CL} is not here (no /work/shared)")
def test_real_nx_file_same_at_once_and_one_by_one(monkeypatch):
    text = REAL_CL.read_text(encoding="utf-8")
    one_by_one, at_once = both_ways(monkeypatch, text)
    assert at_once == one_by_one and one_by_one[0] == "ok"


def test_plain_numbers_are_the_numbers_float_reads():
    """numpy's C parse (used for plain decimal text only) agrees with float() wherever it is used."""
    rng = random.Random(7)

    def token() -> str:
        digits = "0123456789"
        t = rng.choice(["", "+", "-"]) + "".join(rng.choice(digits) for _ in range(rng.randrange(0, 20)))
        if rng.random() < 0.7:
            t += "." + "".join(rng.choice(digits) for _ in range(rng.randrange(0, 20)))
        if rng.random() < 0.3:
            t += rng.choice("eE") + rng.choice(["", "+", "-"]) + "".join(rng.choice(digits) for _ in range(3))
        if rng.random() < 0.1:
            k = rng.randrange(len(t) + 1)
            t = t[:k] + rng.choice("+-.eE,") + t[k:]
        return t

    texts = [",".join(token() for _ in range(rng.randrange(1, 7))) for _ in range(20000)]
    texts += ["", ",", "1,", ",1", "1,,2", "-", ".", "e5", "1e", "1..2", "+-1", "1-2", "1 ,2", "1, 2", "nan", "inf"]
    used = 0
    for text in texts:
        got = apt_module._plain_numbers(text.encode(), text.count(",") + 1)
        if got is None:
            continue
        used += 1
        assert got.tobytes() == np.array([float(t) for t in text.split(",")]).tobytes(), text
    assert used > 10000
