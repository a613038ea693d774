"""The cluster path for real: a two-node Ray cluster started on this machine (loopback only), a sweep through
``--address`` into a root both nodes see, jobs on both nodes, the second node killed mid-sweep, and nothing left
behind. The commands are docs/experiments.md's ("A cluster, step by step")."""

from __future__ import annotations

import dataclasses
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from analysis.experiments import layout
from analysis.experiments.definitions import REACH, SCALES
from analysis.experiments.sessions import alive, processes_naming, session_processes
from analysis.experiments.sweep import build_sweep
from tests.helpers.experiments import check_runs_once as _check_runs_once
from tests.helpers.experiments import check_table as _check_table
from tests.helpers.experiments import env as _env
from tests.helpers.experiments import free_ports as _free_ports

ROOT = Path(__file__).resolve().parents[1]
RAY = Path(sys.executable).with_name("ray")
RAY_STOP_GRACE_S = 16  # `ray stop`'s default --grace-period


def _ports(names: tuple[str, ...], ports: list[int]) -> list[str]:
    """`--<name> <port>` for each name: two nodes on one machine (and other users' Ray) never share one."""
    return [arg for name, port in zip(names, ports, strict=True) for arg in (f"--{name}", str(port))]


def _ray_start(*args: str) -> None:
    proc = subprocess.run([str(RAY), "start", *args], capture_output=True, text=True, env=_env(), timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def _nodes(address: str) -> list[dict]:
    """The live nodes of the cluster, asked by a driver of its own: {"id", "resources"} each."""
    code = (f"import json, ray; ray.init(address={address!r}, logging_level='ERROR'); "
            "print(json.dumps([{'id': n['NodeID'], 'resources': n['Resources']} for n in ray.nodes() "
            "if n['Alive']])); ray.shutdown()")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _raylet(temp_dir: str) -> int:
    (pid,) = [p for p in processes_naming(temp_dir) if b"raylet" in _title(p)]
    return pid


def _title(pid: int, length: int = 200) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()[:length]
    except OSError:
        return b""


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(entry.name))
        except (OSError, ValueError, IndexError):
            continue
    return out


def _running(raylet: int, title: bytes) -> bool:
    """Whether a worker of the raylet `raylet` runs a task titled `title` (Ray titles them ray::<function>)."""
    for pid in _children(raylet):
        try:
            if title in Path(f"/proc/{pid}/cmdline").read_bytes():
                return True
        except OSError:
            continue
    return False


def _cluster_processes(temp_dirs: list[str]) -> dict[int, int]:
    """{pid: start time} of the Ray processes of these nodes: those naming a node's temp folder (GCS, raylet)
    and their descendants (agents, workers: Ray retitles them)."""
    return {pid: start for temp in temp_dirs for pid, start in session_processes(temp).items()}


def _signal(processes: dict[int, int], sig: int) -> None:
    for pid in alive(processes):
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            pass


def _reset_token_cache() -> None:
    """Make this process read its Ray token afresh (an earlier embedded Ray may have cached another); a Ray
    without token authentication (before 2.52) has nothing to reset."""
    try:
        from ray._private.authentication_test_utils import reset_auth_token_state
    except ImportError:
        return
    reset_auth_token_state()


def _token_mode() -> bool:
    """Whether this process's Ray runs clusters with token authentication (the default from Ray 2.61)."""
    try:
        from ray._raylet import AuthenticationMode, get_authentication_mode
    except ImportError:
        return False
    return get_authentication_mode() == AuthenticationMode.TOKEN


@pytest.fixture
def cluster_token(monkeypatch, tmp_path) -> Iterator[Path]:
    """The cluster's token, set up as docs/experiments.md says: one token file that every node and driver
    names with RAY_AUTH_TOKEN_PATH. Ray 2.61 and later run every cluster in token mode, and `ray start` refuses
    to start without a token; this machine's ~/.ray/auth_token (written by any embedded Ray) is left out, so
    the test passes on a machine that never ran Ray as on one that did."""
    path = tmp_path / "auth_token"
    path.write_text(secrets.token_hex(32))
    monkeypatch.delenv("RAY_AUTH_TOKEN", raising=False)  # it would take precedence over the file
    monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", str(path))
    _reset_token_cache()
    yield path
    _reset_token_cache()


@pytest.mark.usefixtures("no_local_ray", "cluster_token")  # the sweep connects this process to the cluster
def test_a_sweep_through_address_runs_on_both_nodes_and_survives_losing_one(monkeypatch, tmp_path):
    pytest.importorskip("ray")
    from analysis.experiments.runner import SweepError, run_sweep

    ci = SCALES["ci"]  # longer runs with frequent checkpoints, so the second node can be lost mid-run
    longer = dataclasses.replace(ci.budgets[REACH], steps=1200,
                                 overrides=tuple((k, 200 if k == "checkpoint_every_steps" else v)
                                                 for k, v in ci.budgets[REACH].overrides))
    monkeypatch.setitem(SCALES, "ci", dataclasses.replace(ci, budgets={REACH: longer}))
    sweep = build_sweep("exp1", "ci")
    root = tmp_path / "shared"  # the folder both nodes see at the same path
    head_tmp, node_tmp = (tempfile.mkdtemp(prefix=p, dir="/tmp") for p in ("rayh", "rayn"))
    node_ports = ("node-manager-port", "object-manager-port", "dashboard-agent-listen-port",
                  "dashboard-agent-grpc-port", "metrics-export-port", "runtime-env-agent-port")
    head_names = ("ray-client-server-port", *node_ports)
    # every port of both nodes chosen at once, so that no two of them are the same
    port, *ports = _free_ports(1 + len(head_names) + len(node_ports))
    head_ports, second_ports = ports[:len(head_names)], ports[len(head_names):]
    address = f"127.0.0.1:{port}"
    common = ["--node-ip-address", "127.0.0.1", "--num-cpus", "1", "--disable-usage-stats"]
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    try:
        _ray_start("--head", "--port", str(port), "--include-dashboard", "false", "--temp-dir", head_tmp,
                   *_ports(head_names, head_ports), *common)
        _ray_start("--address", address, "--temp-dir", node_tmp, "--resources", '{"second_node": 1}',
                   *_ports(node_ports, second_ports), *common)
        nodes = _nodes(address)
        assert len(nodes) == 2
        (second,) = [n["id"] for n in nodes if "second_node" in n["resources"]]
        second_raylet = _raylet(node_tmp)
        # a job that fits no node is refused before anything is submitted or written
        with pytest.raises(SweepError, match=rf"--cpus-per-run 2 is more than the 1 CPUs the largest node of the "
                                             rf"Ray cluster at {address} has"):
            run_sweep(sweep, root, address=address, cpus_per_run=2)
        assert not root.exists()
        if _token_mode():  # a driver with another token is refused in one line, Ray's reason in it
            with monkeypatch.context() as other:
                other.setenv("RAY_AUTH_TOKEN", secrets.token_hex(32))  # before the file, in Ray's order
                _reset_token_cache()
                with pytest.raises(SweepError, match=rf"cannot connect to a Ray cluster at {address}: .*token"):
                    run_sweep(sweep, root, address=address)
            _reset_token_cache()
            assert not root.exists()
        records = sweep.folder(root) / layout.RECORDS
        lost: list[str] = []

        def lose_the_second_node_mid_run():
            """Once a job has finished on the second node and another training run is mid-way there."""
            import threading

            def watch():
                while not lost:
                    done_there = records.exists() and second in records.read_text()
                    mid_run = [d for d in (sweep.folder(root) / "runs").glob("*")
                               if (d / "latest").exists() and not (d / "summary.json").exists()]
                    if done_there and mid_run and _running(second_raylet, b"_train_task"):
                        _signal(_cluster_processes([node_tmp]), signal.SIGKILL)
                        lost.append(second)
                        return
                    if records.exists() and records.read_text().count("\n") >= len(layout.jobs(sweep, root)):
                        return  # the sweep ended first
                    time.sleep(0.1)

            thread = threading.Thread(target=watch, daemon=True)
            thread.start()
            return thread

        watcher = lose_the_second_node_mid_run()
        result = run_sweep(sweep, root, address=address)
        watcher.join()
        assert lost, "the second node was never caught mid-run"
        assert result == {"done": 10, "failed": 0, "total": 10, "failures": {}}  # with the 4 scores
        _check_runs_once(sweep, root)  # every run once, every episode in its metrics once
        ran_on = {r["node_id"] for r in layout.read_records(sweep.folder(root))}
        assert ran_on == {n["id"] for n in nodes}  # jobs ran on both nodes (those of the lost one before it went)
        from analysis.experiments import tables

        tables.write_tables(sweep, root)
        _check_table(sweep, root)
    finally:
        # `ray stop`, to this cluster's processes only (it would stop every Ray of a shared machine): SIGTERM,
        # Ray's grace period of 16 s, then SIGKILL for what is left
        cluster = _cluster_processes([head_tmp, node_tmp])
        _signal(cluster, signal.SIGTERM)
        deadline = time.monotonic() + RAY_STOP_GRACE_S
        while time.monotonic() < deadline and alive(cluster):
            time.sleep(0.5)
        survivors = {pid: _title(pid) for pid in alive(cluster)}
        print(f"left after SIGTERM and the grace period (killed): {survivors}")
        _signal(cluster, signal.SIGKILL)
        while alive(cluster):
            time.sleep(0.1)
    assert not _cluster_processes([head_tmp, node_tmp])  # nothing of the cluster is left, nothing came back
    for temp in (head_tmp, node_tmp):
        shutil.rmtree(temp, ignore_errors=True)


def test_the_ports_chosen_for_a_cluster_are_distinct_and_free():
    ports = _free_ports(14)
    assert len(set(ports)) == 14
    for port in ports:  # each can be bound again now
        with socket.socket() as s:
            s.bind(("127.0.0.1", port))
