"""The command line's process settings: BLAS on one thread unless the user says otherwise; a verb imports
only its own module."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PROBE = ("import factorwind.cli, numpy, threadpoolctl; "
         "print(max(i['num_threads'] for i in threadpoolctl.threadpool_info() if i['user_api'] == 'blas'))")


def blas_threads(**env: str) -> int:
    clean = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    clean["PYTHONPATH"] = str(ROOT)
    out = subprocess.run([sys.executable, "-c", PROBE], env={**clean, **env}, capture_output=True, text=True,
                         check=True, cwd=ROOT)
    return int(out.stdout.strip())


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="OpenBLAS uses one thread on one core anyway")
def test_the_cli_keeps_openblas_on_one_thread_unless_told():
    pytest.importorskip("threadpoolctl")
    assert blas_threads() == 1
    assert blas_threads(OPENBLAS_NUM_THREADS="2") == 2


def test_a_verb_imports_only_its_own_command_module():
    from factorwind.cli import _verbs, build_parser

    assert list(_verbs(build_parser("estimate"))) == ["estimate"]
    assert list(_verbs(build_parser("import"))) == ["import"]  # the module import_.py
    everything = _verbs(build_parser())
    assert {"estimate", "import", "simulate", "map"} <= set(everything)
    assert set(_verbs(build_parser("no-such-verb"))) == set(everything)  # argparse then names the choices
    check = ("import sys\nfrom factorwind.cli import main\ntry:\n    main(['vehicle', '--help'])\n"
             "except SystemExit:\n    pass\n"
             "print(sorted(m for m in sys.modules if m.startswith('factorwind.commands.')))")
    out = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}, cwd=ROOT)
    assert out.stdout.strip().splitlines()[-1] == "['factorwind.commands.vehicle']"
