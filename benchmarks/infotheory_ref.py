"""The ``infotheory`` package (Candadai & Izquierdo 2019) as a reference for `analysis.mi`.

Used by ``tests/test_mi_infotheory.py`` (our ASH equals it to 1e-9) and ``benchmarks/mi.py`` (speed).
infotheory 1.0.1 segfaults on every result call on Python 3.10+ as shipped: its C++ returns a Python object
(``PyFloat_FromDouble``) while its Python wrapper loads the library with ``ctypes.cdll`` (GIL released) and
declares the result ``c_double``. Here the same ``.so`` is loaded with ``ctypes.PyDLL`` and the result
functions declared ``restype = ctypes.py_object``. Misuse makes its C++ call ``exit(1)``, so
`reference_values` runs it in a subprocess, from the repository root:

    python -m benchmarks.infotheory_ref CASES.npz OUT.json

Install: ``pip install infotheory==1.0.01`` (builds from source in about 10 s).
"""

from __future__ import annotations

import ctypes
import functools
import glob
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the repository root


def library_path() -> str:
    """Path of infotheory's compiled ``infotheoryClass*.so``; ImportError if it is not installed."""
    spec = importlib.util.find_spec("infotheory")
    if spec is None or spec.origin is None:
        raise ImportError("infotheory is not installed (pip install infotheory==1.0.01)")
    site = os.path.dirname(os.path.dirname(spec.origin))
    found = glob.glob(os.path.join(site, "infotheoryClass*.so"))
    if not found:
        raise ImportError(f"infotheory is installed but its compiled library is missing under {site}")
    return found[0]


@functools.cache
def _lib() -> ctypes.PyDLL:
    lib = ctypes.PyDLL(library_path())
    lib.InfoTools_new.argtypes = [ctypes.c_int, ctypes.c_int]
    lib.InfoTools_new.restype = ctypes.c_void_p
    lib.delete_instance_of_class.argtypes = [ctypes.c_void_p]
    lib.setEqualIntervalBinning_c_wrapper.argtypes = [ctypes.c_void_p] + [ctypes.py_object] * 3
    lib.addDataPoint_c_wrapper.argtypes = [ctypes.c_void_p, ctypes.py_object]
    for name in ("mutualInfo_c_wrapper", "entropy_c_wrapper"):
        fn = getattr(lib, name)
        fn.argtypes = [ctypes.c_void_p, ctypes.py_object]
        fn.restype = ctypes.py_object  # the fix: the C++ returns a PyObject*, not a double
    return lib


def infotheory_value(
    data: np.ndarray, var_ids: list[int], bins: int, nreps: int, mins=None, maxs=None, kind: str = "mi"
) -> float:
    """In-process: infotheory's MI (``kind="mi"``) or entropy (``"entropy"``) of ``data`` (N, dims).

    Only call this in a subprocess (see `reference_values`): bad arguments make the C++ exit(1).
    """
    lib = _lib()
    data = np.asarray(data, dtype=np.float64)
    dims = data.shape[1]
    mins = data.min(axis=0) if mins is None else np.asarray(mins, dtype=np.float64)
    maxs = data.max(axis=0) if maxs is None else np.asarray(maxs, dtype=np.float64)
    obj = ctypes.c_void_p(lib.InfoTools_new(dims, nreps))
    try:
        lib.setEqualIntervalBinning_c_wrapper(obj, [int(bins)] * dims, [float(v) for v in mins],
                                              [float(v) for v in maxs])
        for row in data.tolist():
            lib.addDataPoint_c_wrapper(obj, row)
        fn = lib.mutualInfo_c_wrapper if kind == "mi" else lib.entropy_c_wrapper
        return float(fn(obj, [int(v) for v in var_ids]))
    finally:
        lib.delete_instance_of_class(obj)


def _main(cases_path: str, out_path: str) -> None:
    cases = np.load(cases_path, allow_pickle=False)
    meta = json.loads(str(cases["meta"]))
    out = []
    for i, m in enumerate(meta):
        t0 = time.perf_counter()
        value = infotheory_value(cases[f"data{i}"], m["var_ids"], m["bins"], m["nreps"],
                                 m.get("mins"), m.get("maxs"), m.get("kind", "mi"))
        out.append({"value": value, "seconds": time.perf_counter() - t0})
    with open(out_path, "w") as f:
        json.dump(out, f)


def reference_values(cases: list[dict], timeout: float = 600.0) -> list[dict]:
    """Runs infotheory on each case in a subprocess; returns ``[{"value", "seconds"}, ...]``.

    A case is ``{"data": (N, dims) array, "var_ids": [...], "bins": int, "nreps": int}`` with optional
    ``"mins"``, ``"maxs"`` (lists) and ``"kind"`` ("mi" or "entropy").

    Raises:
      RuntimeError: the subprocess failed (crash, exit(1) from misuse, timeout).
    """
    with tempfile.TemporaryDirectory() as tmp:
        cases_path = os.path.join(tmp, "cases.npz")
        out_path = os.path.join(tmp, "out.json")
        arrays = {f"data{i}": np.asarray(c["data"], dtype=np.float64) for i, c in enumerate(cases)}
        meta = [{k: v for k, v in c.items() if k != "data"} for c in cases]
        np.savez(cases_path, meta=json.dumps(meta), **arrays)
        try:
            proc = subprocess.run([sys.executable, "-m", "benchmarks.infotheory_ref", cases_path, out_path],
                                  capture_output=True, text=True, timeout=timeout, cwd=ROOT)
        except subprocess.TimeoutExpired as e:
            raise RuntimeError(f"infotheory timed out after {timeout} s") from e
        if proc.returncode != 0:
            raise RuntimeError(f"infotheory subprocess exited {proc.returncode}: {proc.stderr[-2000:]}")
        with open(out_path) as f:
            return json.load(f)


@functools.cache
def unavailable_reason() -> str | None:
    """None if infotheory works here (checked once, in a subprocess), else why not."""
    try:
        library_path()
    except ImportError as e:
        return str(e)
    try:
        rng = np.random.default_rng(0)
        reference_values([{"data": rng.normal(size=(50, 2)), "var_ids": [0, 1], "bins": 5, "nreps": 1}],
                         timeout=60)
    except RuntimeError as e:
        return f"infotheory is installed but does not run: {e}"
    return None


if __name__ == "__main__":
    _main(sys.argv[1], sys.argv[2])
