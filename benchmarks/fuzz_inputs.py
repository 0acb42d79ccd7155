"""Fuzz the readers of untrusted input with Hypothesis: the CAEX reader, the whole AML importer, the
Listing-1 process reader, the service's request decoder and the zipped-project loader.

Each target starts from a real, valid input (the bundled example) and mutates it: bytes flipped, cut,
repeated or inserted, XML values and attribute names replaced, JSON values replaced, zip members renamed,
truncated or given lying headers. A target may refuse its input only with stiffmill's own errors
(``StiffmillError``: ``InputError``/``AmlError``, ``ServiceError``, ``PlanningError``), which carry a
one-line message; anything else (a ``KeyError``, a ``UnicodeDecodeError``, a ``BadZipFile``, a
``RecursionError`` ...) is a finding and fails the run, with the shrunk input that raised it.

    python benchmarks/fuzz_inputs.py                      # 60 s per target
    python benchmarks/fuzz_inputs.py --seconds 5 --target caex

Prints, per target, the executions, how many inputs were accepted and refused, and the uncaught
exceptions (zero is the goal). ``tests/test_fuzz.py`` runs a short, seeded budget of each target with the test suite.
"""
from __future__ import annotations

import argparse
import io
import json
import re
import sys
import tempfile
import time
import traceback
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "square"


@dataclass
class Outcome:
    """What one target saw."""

    executions: int = 0
    accepted: int = 0
    refused: int = 0
    findings: list = field(default_factory=list)


def _expected_errors():
    from stiffmill.core.errors import StiffmillError

    return (StiffmillError,)


# ---- mutations (Hypothesis strategies over a seed input) ------------------------------------------------

def _byte_mutation(st):
    """A strategy turning bytes into mutated bytes: a few edits at random places."""

    @st.composite
    def mutate(draw, data: bytes) -> bytes:
        out = bytearray(data)
        for _ in range(draw(st.integers(1, 4))):
            if not out:
                break
            kind = draw(st.sampled_from(["flip", "cut", "insert", "repeat", "truncate"]))
            i = draw(st.integers(0, len(out) - 1))
            if kind == "flip":
                out[i] = draw(st.integers(0, 255))
            elif kind == "cut":
                del out[i:i + draw(st.integers(1, 64))]
            elif kind == "insert":
                out[i:i] = draw(st.binary(min_size=1, max_size=32))
            elif kind == "repeat":
                n = draw(st.integers(1, 64))
                out[i:i] = bytes(out[i:i + n]) * draw(st.integers(2, 20))
            else:
                del out[i:]
        return bytes(out)

    return mutate


_NASTY_VALUES = ["", " ", "-1", "0", "1e300", "-1e300", "nan", "inf", "1e-300", "12345678901234567890",
                 "abc", "&amp;", "<![CDATA[x]]>", "\u00e9", "0x10", "1,5", "[]", "{}", "null", "true"]


def _xml_mutation(st):
    """Structure-aware edits of an XML text: values, attribute names, units, elements removed or doubled."""

    @st.composite
    def mutate(draw, text: str) -> bytes:
        values = [m.span(1) for m in re.finditer(r"<Value>([^<]*)</Value>", text)]
        attrs = [m.span(1) for m in re.finditer(r'(?:Name|Unit|RefBaseRoleClassPath|refURI|ID)="([^"]*)"', text)]
        out = text
        for _ in range(draw(st.integers(1, 3))):
            kind = draw(st.sampled_from(["value", "attr", "drop", "double"]))
            if kind == "value" and values:
                a, b = draw(st.sampled_from(values))
                new = draw(st.one_of(st.sampled_from(_NASTY_VALUES), st.text(max_size=12)))
                out = out[:a] + _xml_escape(new) + out[b:]
            elif kind == "attr" and attrs:
                a, b = draw(st.sampled_from(attrs))
                new = draw(st.one_of(st.sampled_from(_NASTY_VALUES), st.text(max_size=12)))
                out = out[:a] + _xml_escape(new).replace('"', "") + out[b:]
            elif kind in ("drop", "double"):
                blocks = [m.span() for m in re.finditer(r"<Attribute [^>]*>.*?</Attribute>", out, flags=re.S)]
                if blocks:
                    a, b = draw(st.sampled_from(blocks))
                    out = out[:a] + (out[a:b] * 2 if kind == "double" else "") + out[b:]
            values = [m.span(1) for m in re.finditer(r"<Value>([^<]*)</Value>", out)]
            attrs = [m.span(1) for m in re.finditer(r'(?:Name|Unit|RefBaseRoleClassPath|refURI|ID)="([^"]*)"', out)]
        return out.encode("utf-8", errors="surrogatepass")

    return mutate


def _xml_escape(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def _json_mutation(st):
    """Replace values anywhere in a JSON document by odd ones (types, sizes, unknown keys)."""
    odd = st.one_of(st.none(), st.booleans(), st.integers(-2 ** 70, 2 ** 70), st.floats(allow_nan=False),
                    st.text(max_size=10), st.lists(st.integers(), max_size=3), st.dictionaries(st.text(max_size=5),
                                                                                                st.integers(), max_size=2))

    @st.composite
    def mutate(draw, doc: dict) -> bytes:
        doc = json.loads(json.dumps(doc))
        paths = []

        def walk(x, path):
            paths.append(path)
            if isinstance(x, dict):
                for key, v in x.items():
                    walk(v, path + [key])
            elif isinstance(x, list):
                for i, v in enumerate(x):
                    walk(v, path + [i])

        walk(doc, [])
        for _ in range(draw(st.integers(1, 3))):
            path = draw(st.sampled_from(paths))
            if not path:
                continue
            parent = doc
            for p in path[:-1]:
                parent = parent[p]
            try:
                parent[path[-1]] = draw(odd)
            except (IndexError, KeyError, TypeError):
                pass
        if draw(st.booleans()):
            doc[draw(st.text(min_size=1, max_size=6))] = draw(odd)
        return json.dumps(doc).encode()

    return mutate


# ---- targets --------------------------------------------------------------------------------------------

def _target_caex(st):
    from stiffmill.aml.caex import parse_caex

    text = (EXAMPLE / "square.aml").read_text(encoding="utf-8")
    strategy = st.one_of(_xml_mutation(st)(text), _byte_mutation(st)(text.encode()))

    def run(data: bytes):
        parse_caex("fuzz.aml", data)

    return strategy, run


def _target_aml(st):
    """The whole importer on a project folder whose AML is mutated (its STL, URDF and process file intact)."""
    from stiffmill.aml.ppr import import_aml

    text = (EXAMPLE / "square.aml").read_text(encoding="utf-8")
    folder = Path(tempfile.mkdtemp(prefix="stiffmill-fuzz-"))
    for f in EXAMPLE.iterdir():
        if f.suffix in (".stl", ".urdf", ".xml"):
            (folder / f.name).write_bytes(f.read_bytes())
    strategy = _xml_mutation(st)(text)

    def run(data: bytes):
        path = folder / "square.aml"
        path.write_bytes(data)
        import_aml(path)

    return strategy, run


def _target_process_xml(st):
    from stiffmill.aml.process_xml import read_process_xml

    text = (EXAMPLE / "square_process.xml").read_text(encoding="utf-8")
    folder = Path(tempfile.mkdtemp(prefix="stiffmill-fuzz-"))
    value_edit = st.one_of(st.sampled_from(_NASTY_VALUES), st.text(max_size=8))

    @st.composite
    def mutate(draw):
        spans = [m.span(1) for m in re.finditer(r'(?:name|unit|type|min|max|value|default)="([^"]*)"', text)]
        out = text
        for _ in range(draw(st.integers(1, 3))):
            a, b = draw(st.sampled_from(spans))
            out = out[:a] + _xml_escape(draw(value_edit)).replace('"', "") + out[b:]
            spans = [m.span(1) for m in re.finditer(r'(?:name|unit|type|min|max|value|default)="([^"]*)"', out)]
        return out.encode("utf-8", errors="surrogatepass")

    strategy = st.one_of(mutate(), _byte_mutation(st)(text.encode()))

    def run(data: bytes):
        path = folder / "process.xml"
        path.write_bytes(data)
        read_process_xml(path)

    return strategy, run


def _target_request(st):
    """The service's decoding of a request's attachment (request id and planner options)."""
    from stiffmill.plugin.protocol import parse_meta

    seed = {"request_id": "r-1", "options": {"planner": "dp", "objective": "mean", "seed": 3, "time_limit_s": 5.0,
                                             "k_step": 1.0, "dalpha_step_deg": 1.0, "compliance_units": "N.mm/deg",
                                             "reply": "files", "program_name": "square"}}
    strategy = st.one_of(_json_mutation(st)(seed), _byte_mutation(st)(json.dumps(seed).encode()))

    def run(data: bytes):
        parse_meta(data, "fallback")

    return strategy, run


def _zip_of(files: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, content in files.items():
            try:
                z.writestr(name or "_", content)
            except (IndexError, ValueError):  # names zipfile cannot write (empty after it cuts at a NUL)
                z.writestr("_", content)
    return buf.getvalue()


def _load_project():
    """The project loader the CLI and the worker share (where it lives now)."""
    try:
        from stiffmill.plugin.projects import load_project
    except ImportError:
        from stiffmill.plugin.protocol import load_project
    return load_project


def _target_zip(st):
    """A zipped project: members renamed (also out of the folder), dropped, truncated, headers lying."""
    load_project = _load_project()
    files = {f.name: f.read_bytes() for f in EXAMPLE.iterdir() if f.suffix in (".aml", ".stl", ".urdf", ".xml")}
    names = sorted(files)

    @st.composite
    def mutate(draw):
        members = dict(files)
        for _ in range(draw(st.integers(1, 3))):
            kind = draw(st.sampled_from(["rename", "drop", "truncate", "escape", "bytes"]))
            name = draw(st.sampled_from(names))
            if name not in members:
                continue
            if kind == "rename":
                members[draw(st.text(min_size=1, max_size=12))] = members.pop(name)
            elif kind == "drop":
                members.pop(name)
            elif kind == "truncate":
                members[name] = members[name][:draw(st.integers(0, len(members[name])))]
            elif kind == "escape":
                members[draw(st.sampled_from(["../" + name, "/tmp/" + name, "a/../../" + name]))] = members.pop(name)
        data = _zip_of(members)
        if draw(st.booleans()):
            data = draw(_byte_mutation(st)(data))  # a corrupt archive, sizes and CRCs that lie
        return data

    def run(data: bytes):
        try:
            from stiffmill.plugin.protocol import ENCODING_ZIP
        except ImportError:
            ENCODING_ZIP = "application/zip"
        load_project(data, ENCODING_ZIP)

    return mutate(), run


TARGETS = {"caex": _target_caex, "aml": _target_aml, "process-xml": _target_process_xml,
           "request": _target_request, "zip": _target_zip}


def fuzz(target: str, seconds: float | None = None, examples: int | None = None, seed: int = 0) -> Outcome:
    """Run one target for ``seconds`` or for ``examples`` inputs; the same seed, the same inputs.

    Hypothesis has no wall-clock budget: the run goes in rounds of 200 inputs, each round seeded with
    the next number after ``seed``, until the budget is spent.
    """
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hseed
    from hypothesis import strategies as st

    strategy, run = TARGETS[target](st)
    expected = _expected_errors()
    out = Outcome()
    deadline = None if seconds is None else time.monotonic() + seconds
    remaining = examples if examples is not None else None

    def one_round(round_seed: int, n: int) -> None:
        @hseed(round_seed)
        @settings(max_examples=n, deadline=None, database=None, phases=[Phase.generate],
                  suppress_health_check=list(HealthCheck))
        @given(strategy)
        def check(data):
            if deadline is not None and time.monotonic() > deadline:
                return
            out.executions += 1
            try:
                run(data)
                out.accepted += 1
            except expected:
                out.refused += 1
            except Exception as exc:  # a finding: record it with its input, go on fuzzing
                out.findings.append((f"{type(exc).__name__}: {exc}"[:300], data[:2000], traceback.format_exc(limit=4)))

        check()

    r = 0
    while True:
        if deadline is not None and time.monotonic() > deadline:
            break
        n = 200 if remaining is None else min(200, remaining)
        if n <= 0:
            break
        before = out.executions
        one_round(seed * 100_003 + r, n)
        r += 1
        if remaining is not None:
            remaining -= out.executions - before
        if out.executions == before:
            break
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="budget per target (default 60 s)")
    ap.add_argument("--target", choices=sorted(TARGETS), action="append", help="only these targets")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    total = 0
    for name in args.target or list(TARGETS):
        t0 = time.perf_counter()
        o = fuzz(name, seconds=args.seconds, seed=args.seed)
        dt = time.perf_counter() - t0
        total += len(o.findings)
        print(f"{name:12s} {o.executions:7d} executions in {dt:6.1f} s ({o.executions / dt:7.0f}/s): "
              f"{o.accepted} accepted, {o.refused} refused with a stiffmill error, {len(o.findings)} uncaught")
        seen = set()
        for msg, data, tb in o.findings:
            if msg.split(":")[0] in seen:
                continue
            seen.add(msg.split(":")[0])
            print(f"    UNCAUGHT {msg}\n      input (first bytes): {data[:160]!r}\n      " + tb.strip().replace("\n", "\n      "))
    print(f"uncaught exceptions in all: {total}")
    return 1 if total else 0


if __name__ == "__main__":
    sys.exit(main())
