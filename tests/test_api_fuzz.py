"""Fuzz test of the C API through cffi (issue 16, item 4).

Random sequences of calls on a fresh simulation: bad and good ids, offsets and counts,
NULL buffers (``ffi.NULL``), NaN / inf / absurd configuration values, empty phases,
truncation followed by queries, and every entry point of ``csrc/sphval.h``.  Each call
must return a status, and an error status must come with a fresh, non-empty
``sv_error`` message; nothing may crash.  The fuzz runs in a child interpreter
(``python tests/test_api_fuzz.py``) so that a crash fails the test with the exit code
and the last call (each call is written to a log before it runs) instead of killing
pytest.  Hypothesis runs derandomized: CI runs the same cases every time.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

#: examples (simulations with their call sequences) in CI; make check runs fewer through
#: the sanitized build (SPHVAL_FUZZ_EXAMPLES)
N_EXAMPLES = int(os.environ.get("SPHVAL_FUZZ_EXAMPLES", "400"))
#: calls per simulation (at most)
N_CALLS = 25
STATUSES = {0, 1, 2, 3, 4}
#: a message that no fuzzed call writes (the marker left before each call)
MARKER_N = -12345


def test_api_fuzz(tmp_path: Path) -> None:
    """Run the fuzz in a child process; it reports the number of examples and calls."""
    log = tmp_path / "calls.log"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, __file__, str(log)], capture_output=True,
                          text=True, timeout=600)
    elapsed = time.perf_counter() - t0
    last = log.read_text().splitlines()[-3:] if log.exists() else []
    assert proc.returncode == 0, (
        f"fuzz child exit {proc.returncode} after {elapsed:.1f} s; last calls {last}\n"
        f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    print(f"api fuzz: {report['examples']} examples, {report['calls']} calls "
          f"({report['errors']} error returns) in {report['seconds']:.1f} s")
    # every example ran, and the calls were not all refused up front
    assert report["examples"] == N_EXAMPLES
    assert report["calls"] > 5 * N_EXAMPLES
    assert 0 < report["errors"] < report["calls"]
    assert report["steps"] > 0 and report["created"] > N_EXAMPLES // 4


# ----------------------------------------------------------------------------- child
def _child(log_path: str) -> None:
    import numpy as np
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    if os.environ.get("SPHVAL_FUZZ_CORE"):  # make check: the sanitized build of the core
        core = importlib.import_module(os.environ["SPHVAL_FUZZ_CORE"])
        ffi, lib = core.ffi, core.lib
    else:
        from sphval.core import ffi, lib

    log = open(log_path, "w", buffering=1)  # line-buffered: the crash log
    stats = {"examples": 0, "calls": 0, "errors": 0, "steps": 0, "created": 0}

    weird = st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e308,
                             -1e308, 1e-300, 5e-324, 1e300])
    floats = st.one_of(weird, st.floats(-2.0, 2.0), st.floats(allow_nan=True))
    ints = st.one_of(st.integers(-3, 40), st.sampled_from([-2**31, 2**31 - 1, 10**9,
                                                            -10**9, 2**62]))
    phases = st.one_of(st.sampled_from([0, 1]), ints)  # half of them valid
    config_keys = ["h", "rho0", "sound_speed", "gamma", "alpha_av", "mu", "delta",
                   "rho_dust", "grain_diameter", "drag_k", "theta_min", "deposit_level",
                   "c_cfl", "c_force", "c_visc", "c_drag", "dt_max", "dt_floor",
                   "rho_rel_max", "energy_factor"]
    int_keys = ["dim", "drag_law", "drag_blend", "drag_implicit", "integrator", "effects",
                "coupling_form"]

    op = st.one_of(
        st.tuples(st.just("add"), phases, st.sampled_from([20, 5, 1, 0, 100000001])),
        st.tuples(st.just("truncate"), phases, ints),
        st.tuples(st.just("set"), phases, ints, ints, ints, st.booleans(), floats),
        st.tuples(st.just("get"), phases, ints, ints, ints, st.booleans()),
        st.tuples(st.just("evaluate")),
        st.tuples(st.just("evaluate_effects"), st.integers(0, 2**32 - 1)),
        st.tuples(st.just("advance"), floats, st.integers(-2, 4), st.integers(-1, 4),
                  st.booleans(), st.booleans()),
        st.tuples(st.just("dt_limits"), st.booleans()),
        st.tuples(st.just("fault_info"), st.booleans()),
        st.tuples(st.just("counters"), st.integers(-2, 20), st.booleans(), st.booleans()),
        st.tuples(st.just("pairs"), phases, phases, st.integers(-2, 8), st.booleans(),
                  st.booleans()),
        st.tuples(st.just("threads"), ints),
        st.tuples(st.just("queries"), phases, ints, ints),
        st.tuples(st.just("kernel"), ints, floats, st.integers(-2, 8), st.booleans()),
    )
    example = st.tuples(
        st.sampled_from([2, 3]),
        st.integers(0, 5),  # 0-2: a valid configuration, 3-5: one kind of change
        st.lists(st.tuples(st.sampled_from(config_keys), floats), max_size=1),
        st.lists(st.tuples(st.sampled_from(int_keys), ints), max_size=1),
        st.lists(st.tuples(st.integers(0, 2), st.sampled_from(["periodic", "wall_lo",
                                                                "wall_hi"]),
                           st.integers(-1, 2)), max_size=2),
        st.lists(op, min_size=N_CALLS // 2, max_size=N_CALLS),
    )

    def fresh(sim: Any, status: int, what: str) -> None:
        """An error status has a non-empty message written by this call."""
        stats["calls"] += 1
        assert status in STATUSES, (what, status)
        if status != lib.SV_OK:
            stats["errors"] += 1
            msg = ffi.string(lib.sv_error(sim)).decode()
            assert msg and str(MARKER_N) not in msg, (what, status, msg)

    def ci(v: int) -> int:
        """The value as a C int (arguments of type int saturate at its range)."""
        return max(min(v, 2**31 - 1), -2**31)

    def marker(sim: Any) -> None:
        assert lib.sv_add_particles(sim, 0, MARKER_N) == lib.SV_ERR_ARG

    def dbuf(n: int, value: float) -> Any:
        return ffi.new("double[]", [value] * max(n, 1))

    def run_example(ex: Any) -> None:
        dim, mode, fkeys, ikeys, flags, ops = ex
        fkeys, ikeys, flags = (fkeys if mode == 3 else [], ikeys if mode == 4 else [],
                               flags if mode == 5 else [])
        cfg = ffi.new("sv_config *")
        lib.sv_config_default(cfg, dim)
        cfg.h = 0.05
        for a in range(dim):
            cfg.hi[a] = 1.0
        for k, v in fkeys:
            setattr(cfg, k, v)
        for k, v in ikeys:
            setattr(cfg, k, ci(v) if k != "effects" else v % 2**32)
        for a, name, v in flags:
            getattr(cfg, name)[a] = v
        out = ffi.new("sv_sim **")
        err = ffi.new("char[256]")
        log.write(f"create {dim} {fkeys} {ikeys} {flags}\n")
        st_ = lib.sv_create(cfg, out, err, 256)
        stats["calls"] += 1
        assert st_ in STATUSES
        stats["examples"] += 1
        if st_ != lib.SV_OK:
            stats["errors"] += 1
            assert ffi.string(err).decode(), "sv_create error without a message"
            assert out[0] == ffi.NULL
            return
        stats["created"] += 1
        sim = ffi.gc(out[0], lib.sv_destroy)
        count = [0, 0]
        for o in ops:
            log.write(f"{o}\n")
            marker(sim)
            name = o[0]
            if name == "add":
                _, ph, n = o
                ph = ci(ph)
                s = lib.sv_add_particles(sim, ph, n)
                if s == lib.SV_OK:
                    count[ph] += n
                    # a few valid particles inside the box so that steps can run
                    rng = np.random.default_rng(n)
                    for f, lo, hi in ((lib.SV_F_X, 0.0, 1.0), (lib.SV_F_Y, 0.0, 1.0),
                                      (lib.SV_F_MASS, 0.1, 1.0)):
                        vals = rng.uniform(lo, hi, n)
                        lib.sv_set_field(sim, ph, f, count[ph] - n, n, ffi.from_buffer(
                            "double[]", vals))
                    lib.sv_set_field(sim, ph, lib.SV_F_RHOHAT, count[ph] - n, n,
                                     dbuf(n, 1000.0 if ph == 0 else 300.0))
                    marker(sim)
                fresh(sim, s, str(o))
            elif name == "truncate":
                _, ph, n = o
                ph = ci(ph)
                s = lib.sv_truncate(sim, ph, n)
                if s == lib.SV_OK:
                    count[ph] = n
                fresh(sim, s, str(o))
            elif name == "set":
                _, ph, f, off, n, null, value = o
                # a buffer of n values, or of one value when n is beyond any phase size
                # (more than 1,000: the core must refuse the range before reading)
                size = n if 0 <= n <= 1000 else 1
                buf = ffi.NULL if null else dbuf(size, value)
                fresh(sim, lib.sv_set_field(sim, ci(ph), ci(f), off, n, buf), str(o))
            elif name == "get":
                _, ph, f, off, n, null = o
                size = n if 0 <= n <= 1000 else 1
                buf = ffi.NULL if null else dbuf(size, 0.0)
                fresh(sim, lib.sv_get_field(sim, ci(ph), ci(f), off, n, buf), str(o))
            elif name == "evaluate":
                fresh(sim, lib.sv_evaluate(sim), str(o))
            elif name == "evaluate_effects":
                fresh(sim, lib.sv_evaluate_effects(sim, o[1]), str(o))
            elif name == "advance":
                _, t_end, max_steps, cap, null_diag, null_done = o
                diag = ffi.NULL if null_diag else dbuf(max(cap, 0) * lib.SV_NDIAG, 0.0)
                done = ffi.NULL if null_done else ffi.new("long *")
                if not null_diag and cap < 0:
                    cap = 0
                s = lib.sv_advance(sim, t_end, max_steps, diag, cap, done)
                if done != ffi.NULL:
                    assert 0 <= done[0] <= max(max_steps, 0)
                    stats["steps"] += done[0]
                fresh(sim, s, str(o))
            elif name == "dt_limits":
                buf = ffi.NULL if o[1] else ffi.new("double[5]")
                fresh(sim, lib.sv_dt_limits(sim, buf), str(o))
            elif name == "fault_info":
                buf = ffi.NULL if o[1] else ffi.new("sv_fault *")
                fresh(sim, lib.sv_fault_info(sim, buf), str(o))
            elif name == "counters":
                _, n, null_p, null_q = o
                p = ffi.NULL if null_p else ffi.new("unsigned long long[]", max(n, 1))
                q = ffi.NULL if null_q else ffi.new("unsigned long long[]", max(n, 1))
                fresh(sim, lib.sv_counters(sim, p, q, n), str(o))
            elif name == "pairs":
                _, t, s_, cap, null_buf, null_total = o
                size = max(cap, 1)
                bufs = [ffi.NULL] * 5 if null_buf else [
                    ffi.new("long[]", size), ffi.new("long[]", size), dbuf(size, 0.0),
                    dbuf(size, 0.0), dbuf(size, 0.0)]
                total = ffi.NULL if null_total else ffi.new("long *")
                fresh(sim, lib.sv_neighbour_pairs(sim, ci(t), ci(s_), cap, *bufs, total),
                      str(o))
            elif name == "threads":
                s = lib.sv_set_threads(sim, ci(o[1]))
                fresh(sim, s, str(o))
            elif name == "queries":
                _, ph, k, f = o
                n = lib.sv_count(sim, ci(ph))
                assert n == (count[ph] if ph in (0, 1) else -1), (o, n, count)
                assert isinstance(lib.sv_time(sim), float) and lib.sv_steps(sim) >= 0
                kk = ci(k)
                assert ffi.string(lib.sv_effect_name(kk)) and ffi.string(
                    lib.sv_field_name(ci(f)))
                assert lib.sv_effect_is_rate(kk) in (0, 1)
                stats["calls"] += 1
            elif name == "kernel":
                _, d, h, n, null = o
                d = ci(d)
                bufs = [ffi.NULL] * 4 if null else [dbuf(n, 0.5 * abs(h) if math.isfinite(h)
                                                          else 0.1) for _ in range(4)]
                s = lib.sv_kernel_eval(d, h, n, *bufs)
                stats["calls"] += 1  # stateless: no handle, no message
                assert s in STATUSES
                if s != lib.SV_OK:
                    stats["errors"] += 1

    @settings(max_examples=N_EXAMPLES, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(example)
    def fuzz(ex: Any) -> None:
        run_example(ex)

    t0 = time.perf_counter()
    fuzz()
    stats["seconds"] = time.perf_counter() - t0
    # hypothesis may replay a failing example; the count is of examples run
    stats["examples"] = min(stats["examples"], N_EXAMPLES)
    print(json.dumps(stats))


if __name__ == "__main__":
    _child(sys.argv[1])
