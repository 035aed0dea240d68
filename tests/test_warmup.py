"""The kernels' one-time compilation: detected, announced, and timed apart from the work."""

import subprocess
import sys
import textwrap
import types

from baselines import warmup

_MODULE = textwrap.dedent("""
    from numba import njit

    @njit(cache=True)
    def twice(x):
        return 2.0 * x
""")


def test_needs_compiling_reads_numba_s_cache_index(tmp_path):
    (tmp_path / "fresh_kernel.py").write_text(_MODULE)
    probe = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(tmp_path)!r})
        from fresh_kernel import twice
        from auv_current_env.compiled.support import needs_compiling
        before = needs_compiling((twice,))
        twice(1.0)
        print(before, needs_compiling((twice,)))
    """)
    first = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.split()
    assert first == ["True", "False"]      # nothing cached; compiled in this process
    second = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.split()
    assert second == ["False", "False"]    # the first process left machine code in the cache


def test_compile_kernels_announces_a_real_compilation_only(monkeypatch):
    said: list[str] = []
    warmup.compile_kernels(said.append)
    assert not warmup.needs_compiling()  # every entry kernel, the envs' and the solver's, is compiled now
    from baselines.optimal import kernels as solver_kernels

    assert not solver_kernels.needs_compiling()
    said.clear()
    warmup.compile_kernels(said.append)
    assert said == []
    monkeypatch.setattr(warmup, "needs_compiling", lambda *a, **k: True)
    clock = iter([100.0, 102.75])   # the seconds it reports are those between its start and its end
    monkeypatch.setattr(warmup, "time", types.SimpleNamespace(perf_counter=lambda: next(clock)))
    assert warmup.compile_kernels(said.append) == 2.75
    assert said == [warmup.COMPILE_NOTICE]


def test_numpy_only_compiles_nothing(monkeypatch):
    monkeypatch.setenv("AUV_CURRENT_ENV_NUMPY", "1")
    said: list[str] = []
    assert warmup.compile_kernels(said.append) == 0.0
    assert said == []
