"""The C host's float formatting (format_real in fltrack/toolchains/c/fmi2_host.c: the shortest digits
that read back, made from one 17-digit printf) writes exactly what Python's repr writes:
random bit patterns, subnormals, every power of two, exact binary ties at every digit
count, round decimals and the times of a run."""
import random
import shutil
import struct
import subprocess

import pytest

from fltrack.toolchains.c_host import FMI3_SHIM_SOURCE, HOST_SOURCE, fmi2_headers

HARNESS = r"""
#define main host_main
#include "fmi2_host.c"
#undef main
int main(void) {
    unsigned long long b; double x; char out[64];
    while (scanf("%llx", &b) == 1) { memcpy(&x, &b, 8); format_real(out, sizeof out, x); puts(out); }
    return 0;
}
"""


def _values():
    r = random.Random(11)
    vals = [struct.unpack("<d", struct.pack("<Q", r.getrandbits(64)))[0] for _ in range(30000)]
    vals += [round(r.uniform(-100, 100), r.randint(0, 17)) for _ in range(10000)]
    vals += [r.uniform(-1, 1) * 10.0 ** r.randint(-30, 30) for _ in range(10000)]
    vals += [s * 2.0 ** k for k in range(-1074, 1024) for s in (1, -1)]
    vals += [m / 2.0 ** k * 10.0 ** (k % 20) for k in range(1, 60) for m in range(1, 400, 7)]
    vals += [i * 0.01 for i in range(4001)]
    vals += [0.0, -0.0, 5e-324, 1.7976931348623157e308, 2.2250738585072014e-308, 0.1, 1 / 3,
             9.999999999999999e22, 1e16, 1e15, 123456789012345678.0, 0.5, 0.25, 0.125]
    return [v for v in vals if v == v and abs(v) != float("inf")]


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_the_c_host_writes_floats_as_repr(tmp_path):
    (tmp_path / "harness.c").write_text(HARNESS)
    shutil.copy(HOST_SOURCE, tmp_path / "fmi2_host.c")
    exe = tmp_path / "harness"
    subprocess.run(["gcc", "-std=c99", "-O2", f"-I{fmi2_headers()}", f"-I{tmp_path}",
                    str(tmp_path / "harness.c"), str(FMI3_SHIM_SOURCE), "-o", str(exe), "-ldl",
                    "-lm"], check=True)   # the host calls the FMI 3 shim (fmi3_shim.c)
    vals = _values()
    stdin = "".join("%x\n" % struct.unpack("<Q", struct.pack("<d", v))[0] for v in vals)
    got = subprocess.run([str(exe)], input=stdin, capture_output=True, text=True,
                         check=True).stdout.splitlines()
    want = [repr(v) for v in vals]
    assert len(got) == len(want)
    bad = [(w, g) for w, g in zip(want, got) if w != g]
    assert not bad, bad[:10]
