"""A short, seeded run of the fuzz harness (benchmarks/fuzz_inputs.py) over every reader of untrusted input:
no input may end in anything but stiffmill's own one-line errors."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

pytest.importorskip("hypothesis")
HARNESS = Path(__file__).resolve().parents[1] / "benchmarks" / "fuzz_inputs.py"


def _harness():
    spec = importlib.util.spec_from_file_location("fuzz_inputs", HARNESS)
    if "fuzz_inputs" not in sys.modules:
        mod = importlib.util.module_from_spec(spec)
        sys.modules["fuzz_inputs"] = mod  # dataclasses look their module up
        spec.loader.exec_module(mod)
    return sys.modules["fuzz_inputs"]


@pytest.mark.parametrize("target", ["caex", "aml", "process-xml", "request", "zip"])
def test_no_input_escapes_as_an_uncaught_exception(target):
    fuzz = _harness()
    out = fuzz.fuzz(target, examples=120, seed=11)
    assert out.executions == 120
    assert out.refused > 0  # the mutations do reach the checks
    assert not out.findings, "\n".join(f"{m}\n{tb}" for m, _, tb in out.findings[:3])
