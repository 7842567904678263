"""Same inputs, same bytes -- across processes, not only across two calls on one cached
object: renders, procedural albedo and the 2D mapping are compared by sha256 between two
fresh interpreters."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

SCRIPT = """
import hashlib
from eri3d.app.demo import DemoSettings, run_case, CASES
from eri3d.faces import skin_albedo
s = DemoSettings.quick(size=96, texture_size=256, subdivisions=1, shadings=("lambert",))
studio = s.studio()
out = run_case(studio, s, CASES[0], "lambert")
h = hashlib.sha256()
for arr in (skin_albedo("olive", seed=5, size=256), studio.shoot(s.person_b, "smile").linear, out.b_eri, out.ratio):
    h.update(arr.tobytes())
print(h.hexdigest())
"""


@pytest.mark.gl
def test_renders_albedo_and_mapping_are_byte_identical_across_processes():
    # two fresh interpreters at once (each is mostly imports and compilation: on two cores
    # this halves the test's time; they share nothing but the numba cache)
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", SCRIPT], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for _ in range(2)
    ]
    outputs = [p.communicate() for p in procs]
    for p, (_, err) in zip(procs, outputs):
        assert p.returncode == 0, err
    digests = [out for out, _ in outputs]
    assert len(digests[0].strip()) == 64
    assert digests[0] == digests[1]
