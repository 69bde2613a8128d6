"""A private single-node Slurm cluster (munged, slurmctld, slurmd): tests, benchmarks, trials.

Everything lives in one folder the caller owns: the munge key and socket, ``slurm.conf``,
state, spool, logs and pid files. Clients find it through ``SLURM_CONF`` (and the munge
socket named in the config), so nothing system-wide is touched and the daemons are
stopped by their own pids. Needs Debian's ``slurm-wlm`` and ``munge`` (scripts/setup.sh
installs them) and root, as slurmd runs jobs as their submitter.

Also a command for trying the farm by hand::

    python -m realtime.farm.localslurm start /tmp/myslurm   # prints export SLURM_CONF=...
    python -m realtime.farm.localslurm stop /tmp/myslurm
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

DAEMONS = ("munged", "slurmctld", "slurmd")
NODE = "farmnode"


class SlurmUnavailable(RuntimeError):
    """Why a local Slurm cluster cannot run on this machine."""


def _free_ports(count: int) -> list[int]:
    socks = []
    try:
        for _ in range(count):
            s = socket.socket()
            s.bind(("127.0.0.1", 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def _which(name: str) -> str:
    found = shutil.which(name) or shutil.which(name, path="/usr/sbin:/sbin")
    if found is None:
        raise SlurmUnavailable(f"{name} is not installed (Debian packages slurm-wlm and munge; "
                               "scripts/setup.sh installs them)")
    return found


def _config(folder: Path, ports: list[int], cpus: int) -> str:
    user = "root"
    return f"""\
# Written by realtime.farm.localslurm: one node on localhost, private state and ports.
ClusterName=realtimefarm
SlurmctldHost={socket.gethostname().split(".")[0]}(127.0.0.1)
MailProg=/bin/true
SlurmctldPort={ports[0]}
SlurmdPort={ports[1]}
SlurmUser={user}
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket={folder / "munge.socket"}
CredType=cred/munge
StateSaveLocation={folder / "state"}
SlurmdSpoolDir={folder / "spool"}
SlurmctldPidFile={folder / "slurmctld.pid"}
SlurmdPidFile={folder / "slurmd.pid"}
SlurmctldLogFile={folder / "slurmctld.log"}
SlurmdLogFile={folder / "slurmd.log"}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MinJobAge=3600
ReturnToService=2
MpiDefault=none
SwitchType=switch/none
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName={NODE} NodeAddr=127.0.0.1 NodeHostname={socket.gethostname()} CPUs={cpus} State=UNKNOWN
PartitionName=farm Nodes={NODE} Default=YES MaxTime=INFINITE State=UP
"""


def start(folder: str | Path, timeout: float = 60.0) -> dict[str, str]:
    """Start the cluster in ``folder``; return the environment clients need."""
    if os.geteuid() != 0:
        raise SlurmUnavailable("a local slurmd needs root (it runs jobs as their submitter)")
    exe = {name: _which(name) for name in DAEMONS}
    _which("sbatch")
    folder = Path(folder).resolve()
    for sub in ("state", "spool", "munge"):
        (folder / sub).mkdir(parents=True, exist_ok=True)
    folder.chmod(0o755)
    (folder / "munge").chmod(0o700)
    key = folder / "munge" / "munge.key"
    if not key.exists():
        key.write_bytes(os.urandom(1024))
        key.chmod(0o400)
    cpus = os.cpu_count() or 1
    conf = folder / "slurm.conf"
    conf.write_text(_config(folder, _free_ports(2), cpus), encoding="utf-8")
    env = {**os.environ, "SLURM_CONF": str(conf)}
    try:
        _run([exe["munged"], f"--key-file={key}", f"--socket={folder / 'munge.socket'}",
              f"--pid-file={folder / 'munged.pid'}", f"--log-file={folder / 'munged.log'}",
              f"--seed-file={folder / 'munge' / 'munged.seed'}", "--force"], env)
        _run([exe["slurmctld"], "-c", "-f", str(conf)], env)
        _run([exe["slurmd"], "-N", NODE, "-f", str(conf)], env)
        _wait_idle(env, folder, timeout)
    except BaseException:
        stop(folder)
        raise
    return {"SLURM_CONF": str(conf)}


def _run(cmd: list[str], env: dict[str, str]) -> None:
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)
    if proc.returncode != 0:
        raise SlurmUnavailable(f"{Path(cmd[0]).name} did not start: "
                               f"{(proc.stderr or proc.stdout).strip()[-500:]}")


def _wait_idle(env: dict[str, str], folder: Path, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    last = ""
    while time.monotonic() < deadline:
        proc = subprocess.run(["sinfo", "-h", "-N", "-o", "%T"], env=env, capture_output=True,
                              text=True, timeout=30)
        last = (proc.stdout + proc.stderr).strip()
        if proc.returncode == 0 and last.startswith("idle"):
            return
        time.sleep(0.5)
    logs = "".join((folder / f"{d}.log").read_text(errors="replace")[-400:]
                   for d in ("slurmctld", "slurmd") if (folder / f"{d}.log").exists())
    raise SlurmUnavailable(f"the node did not come up within {timeout:.0f} s "
                           f"(sinfo: {last!r}); logs: {logs}")


def stop(folder: str | Path) -> None:
    """Stop the daemons this folder's pid files name (only those), newest first."""
    folder = Path(folder).resolve()
    for name in reversed(DAEMONS):
        pid_file = folder / f"{name}.pid"
        try:
            pid = int(pid_file.read_text().strip())
        except (OSError, ValueError):
            continue
        try:
            os.kill(pid, signal.SIGTERM)
        except ProcessLookupError:
            continue
        for _ in range(100):
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.1)
        else:
            os.kill(pid, signal.SIGKILL)


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] not in ("start", "stop"):
        sys.exit("usage: python -m realtime.farm.localslurm start|stop FOLDER")
    if sys.argv[1] == "start":
        for key, value in start(sys.argv[2]).items():
            print(f"export {key}={value}")
    else:
        stop(sys.argv[2])
