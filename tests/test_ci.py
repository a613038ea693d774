"""`.ci/run` with stand-ins for apt-get, id and python3.11: the Vulkan driver install is best effort, and the
README's test command runs with pytest's exit status passed on."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README_TEST_COMMAND = "python3.11 -m venv .venv && .venv/bin/pip install -e '.[dev]' && .venv/bin/python -m pytest"


def _stub(path: Path, body: str) -> None:
    path.write_text("#!/usr/bin/env bash\n" + body + "\n")
    path.chmod(0o755)


def _run_ci(tmp_path: Path, uid: int, apt_status: int, pytest_status: int) -> tuple[int, str]:
    repo, stubs = tmp_path / "repo", tmp_path / "bin"
    (repo / ".ci").mkdir(parents=True)
    stubs.mkdir()
    shutil.copy(ROOT / ".ci" / "run", repo / ".ci" / "run")
    log = tmp_path / "log"
    _stub(stubs / "id", f"echo {uid}")
    _stub(stubs / "apt-get", f'echo "apt-get $*" >> {log}; exit {apt_status}')
    venv_python = f'echo "python $*" >> {log}; exit {pytest_status}'
    _stub(stubs / "python3.11", f"""echo "python3.11 $*" >> {log}; mkdir -p .venv/bin
printf '#!/usr/bin/env bash\\necho "pip $*" >> {log}\\n' > .venv/bin/pip
printf '#!/usr/bin/env bash\\n%s\\n' '{venv_python}' > .venv/bin/python
chmod +x .venv/bin/pip .venv/bin/python""")
    env = {**os.environ, "PATH": f"{stubs}{os.pathsep}{os.environ['PATH']}"}
    done = subprocess.run(["bash", str(repo / ".ci" / "run")], env=env, cwd=tmp_path, capture_output=True,
                          text=True)
    return done.returncode, log.read_text() if log.exists() else ""


def test_ci_runs_the_readme_test_command():
    assert README_TEST_COMMAND in (ROOT / "README.md").read_text()
    assert (ROOT / ".ci" / "run").read_text().rstrip().endswith(README_TEST_COMMAND)


@pytest.mark.parametrize("pytest_status", [0, 1, 5])
def test_ci_installs_the_vulkan_driver_as_root_and_passes_on_pytests_status(tmp_path, pytest_status):
    status, log = _run_ci(tmp_path, uid=0, apt_status=0, pytest_status=pytest_status)
    assert status == pytest_status
    lines = log.splitlines()
    assert lines[0] == "apt-get update -qq"
    assert lines[1].startswith("apt-get install -y") and "--no-install-recommends" in lines[1]
    assert lines[1].endswith("mesa-vulkan-drivers")
    assert lines[2:] == ["python3.11 -m venv .venv", "pip install -e .[dev]", "python -m pytest"]


def test_ci_goes_on_when_the_driver_cannot_be_installed(tmp_path):
    status, log = _run_ci(tmp_path, uid=0, apt_status=100, pytest_status=0)
    assert status == 0 and log.splitlines()[-1] == "python -m pytest"


def test_ci_does_not_call_apt_get_when_not_root(tmp_path):
    status, log = _run_ci(tmp_path, uid=1000, apt_status=0, pytest_status=0)
    assert status == 0 and "apt-get" not in log and log.splitlines()[-1] == "python -m pytest"
