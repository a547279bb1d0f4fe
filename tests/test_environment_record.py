"""The environment record (``environment.json``): its parts, its tags, and that taking it imports nothing heavy."""

from __future__ import annotations

import json
import subprocess
import sys

from sgnav import environment_record
from tests.conftest import TOY_OVERRIDES, run_sgnav, sgnav_env

KEYS = {"schema", "recorded_at", "packages", "sgnav", "python", "platform", "cpu", "numpy_simd", "blas", "numba",
        "environment_variables"}


def test_record_holds_versions_platform_cpu_simd_blas_and_variables(monkeypatch):
    monkeypatch.setenv("NPY_DISABLE_CPU_FEATURES", "AVX512F")
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    record = environment_record.collect(commit="abc123")
    assert set(record) == KEYS
    json.dumps(record)  # plain JSON
    packages = record["packages"]
    assert set(environment_record.PACKAGES) == set(packages)
    assert packages["numpy"] and packages["scipy"] and packages["mlflow"] and packages["hydra-core"]
    assert packages["sgnav"] == record["sgnav"]["version"] and record["sgnav"]["commit"] == "abc123"
    assert record["python"]["version"] == ".".join(map(str, sys.version_info[:3]))
    assert record["platform"]["machine"]
    assert record["cpu"]["count"] >= 1 and record["cpu"]["model"]
    simd = record["numpy_simd"]
    assert {"baseline", "found", "not_found"} <= set(simd) and isinstance(simd["found"], list)
    assert record["blas"]["numpy_build"] is not None
    assert {"NPY_DISABLE_CPU_FEATURES": "AVX512F", "OMP_NUM_THREADS": "1"}.items() <= record["environment_variables"].items()
    assert set(record["environment_variables"]) <= set(environment_record.ENVIRONMENT_VARIABLES)


def test_tags_are_short_and_prefixed():
    record = environment_record.collect(commit="abc123")
    record["environment_variables"] = {"OMP_NUM_THREADS": "4"}
    record["packages"]["not-installed"] = None
    tags = environment_record.environment_tags(record)
    assert all(k.startswith("sgnav.environment.") for k in tags)
    assert all(0 < len(v) <= environment_record.TAG_VALUE_LIMIT for v in tags.values())
    assert tags["sgnav.environment.numpy"] == record["packages"]["numpy"]
    assert tags["sgnav.environment.commit"] == "abc123"
    assert tags["sgnav.environment.var.OMP_NUM_THREADS"] == "4"
    assert "sgnav.environment.not-installed" not in tags


def test_cpu_flags_of_x86_and_arm(tmp_path):
    x86 = tmp_path / "x86"
    x86.write_text("processor\t: 0\nmodel name\t: Some CPU @ 3GHz\nflags\t\t: fpu sse2 avx2  avx512f\n\n"
                   "processor\t: 1\nmodel name\t: Some CPU @ 3GHz\nflags\t\t: fpu\n")
    assert environment_record.cpu_info(x86)["model"] == "Some CPU @ 3GHz"
    assert environment_record.cpu_info(x86)["flags"] == "fpu sse2 avx2 avx512f"
    arm = tmp_path / "arm"
    arm.write_text("processor\t: 0\nBogoMIPS\t: 50.00\nFeatures\t: fp asimd sve\nCPU part\t: 0xd0c\n")
    assert environment_record.cpu_info(arm)["flags"] == "fp asimd sve"
    assert environment_record.cpu_info(tmp_path / "missing")["flags"] is None


def test_taking_the_record_imports_no_torch_scipy_or_numba():
    probe = ("import sys\nfrom sgnav import environment_record\nenvironment_record.collect()\n"
             "print(' '.join(sorted(m.split('.')[0] for m in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", probe], env=sgnav_env(), capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert not set(out.stdout.split()) & {"torch", "scipy", "numba", "mlflow"}


def test_a_run_writes_environment_json_in_its_run_dir(workdir):
    result = run_sgnav([*TOY_OVERRIDES, "env.num_episodes=1"], workdir)
    assert result.returncode == 0, result.stderr[-2000:]
    (path,) = workdir.glob(f"runs/default/*/{environment_record.ENVIRONMENT_FILE}")
    record = json.loads(path.read_text())
    assert set(record) == KEYS
    assert record["environment_variables"]["SGNAV_PLUGINS"] == "tests.plugins.toy"
