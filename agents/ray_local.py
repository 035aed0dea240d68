"""A throw-away local multi-node Ray cluster, for tests and benchmarks.

:class:`LocalCluster` starts a head and any number of worker nodes on this machine as ``ray start --block``
processes: 127.0.0.1 only, a free port picked at start, ``num_cpus`` CPUs a node (default one), no GPU, no
dashboard, a 100 MB object store, Ray's token authentication and usage statistics off, a temporary folder of
its own. :meth:`LocalCluster.stop` ends every node it started (SIGTERM, then SIGKILL of the node's process
group) and removes the folder; used as a context manager it stops them also when the body raises::

    with LocalCluster() as cluster:          # the head is up
        cluster.add_worker()                 # and a second node
        subprocess.run(["auv-sweep", ..., "--address", cluster.address], env=cluster.env)

Not for real clusters (``docs/distributed.md`` says how to start those): no authentication, loopback only.
Ray itself is not imported here; the ``ray`` executable beside this Python (the ``ray`` extra) is run.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from auv_current_env import checks

#: Ray's smallest object store, in bytes.
MIN_OBJECT_STORE = 78_643_200

#: A few hundred env steps a trial, for the sweep tests and ``benchmarks/sweep_scaling.py``: a PPO
#: hyperparameter file (rl-zoo3 layout) with 64-step rollouts, one epoch and a 16-unit network, so that a
#: trial's cost is mostly the env and the pipeline, not gradient steps (``-n`` sets the budget).
TINY_PPO = """\
default:
  policy: MlpPolicy
  n_timesteps: 512
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false}
  env_kwargs: {action_mode: heading-los, control_period: 30.0}
  n_steps: 64
  batch_size: 64
  n_epochs: 1
  learning_rate: 3.0e-4
  policy_kwargs: "dict(net_arch=dict(pi=[16], vf=[16]), activation_fn=nn.Tanh, log_std_init=-1.5)"
"""


class ClusterError(RuntimeError):
    """A local node did not start, or a process expected in it is missing (the message carries the node logs)."""


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now (the OS's pick)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def children(pid: int) -> list[int]:
    """The child processes of ``pid``, whichever of its threads started them (Linux ``/proc``)."""
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError):
            out += [int(p) for p in (task / "children").read_text().split()]
    return out


def process_name(pid: int) -> str:
    """The command name of ``pid`` (``/proc/PID/comm``), ``""`` when it is gone."""
    try:
        return Path(f"/proc/{pid}/comm").read_text().strip()
    except OSError:
        return ""


def local_ray_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """The environment for the nodes and for the drivers that join them.

    ``base`` (default ``os.environ``) without ``RAY_ADDRESS`` (a driver joins the cluster it is given), plus: no
    token authentication (127.0.0.1 only; Ray 2.61 would otherwise write a token to ``~/.ray``), no usage
    statistics, ``MPLBACKEND=Agg``, a dead node noticed within a few seconds rather than Ray's default ~30 s, and
    Tune's experiment state written every second (so that a restored sweep sees the latest completions).
    """
    env = {k: v for k, v in (os.environ if base is None else base).items() if k != "RAY_ADDRESS"}
    env.update(RAY_AUTH_MODE="disabled", RAY_USAGE_STATS_ENABLED="0", MPLBACKEND="Agg",
               RAY_health_check_period_ms="500", RAY_health_check_timeout_ms="1000",
               RAY_health_check_failure_threshold="3", RAY_health_check_initial_delay_ms="1000",
               TUNE_GLOBAL_CHECKPOINT_S="1")
    return env


class LocalCluster:
    """Head and workers as ``ray start --block`` processes of this process; :meth:`stop` ends them all.

    Arguments:
        num_cpus: CPUs each node offers Ray (an integer >= 1; default 1, so that a one-CPU trial per node runs).
        object_store_memory: bytes of each node's object store (>= :data:`MIN_OBJECT_STORE`; default 100 MB).
        start_timeout: seconds to wait for a node to join (> 0).

    Attributes: ``address`` (``127.0.0.1:PORT``, for ``--address`` / ``ray.init``), ``env`` (the environment
    every process that joins must use, :func:`local_ray_env`), ``nodes`` (the ``ray start`` processes, the head
    first), ``temp`` (Ray's temporary folder, short because Ray's socket paths are length-limited).
    """

    def __init__(self, num_cpus: int = 1, object_store_memory: int = 100_000_000, start_timeout: float = 120.0) -> None:
        self.num_cpus = checks.integer("num_cpus", num_cpus, at_least=1)
        self.object_store_memory = checks.integer("object_store_memory", object_store_memory,
                                                  at_least=MIN_OBJECT_STORE)
        self.start_timeout = checks.positive("start_timeout", start_timeout, "s")
        self.temp = tempfile.mkdtemp(prefix="rt", dir="/tmp")
        self.port = free_port()
        self.address = f"127.0.0.1:{self.port}"
        self.env = local_ray_env()
        self.nodes: list[subprocess.Popen] = []
        self.logs: list[Path] = []

    def __enter__(self) -> LocalCluster:
        try:
            self.start_head()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _start(self, extra: list[str]) -> subprocess.Popen:
        log = Path(self.temp) / f"node{len(self.nodes)}.log"
        self.logs.append(log)
        cmd = [str(Path(sys.executable).with_name("ray")), "start", *extra, "--node-ip-address=127.0.0.1",
               f"--num-cpus={self.num_cpus}", "--num-gpus=0", f"--object-store-memory={self.object_store_memory}",
               "--disable-usage-stats", "--block"]
        with open(log, "w") as fh:
            # a session of its own: stop() can kill the node's whole process group
            proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=self.env, start_new_session=True)
        self.nodes.append(proc)
        return proc

    def start_head(self) -> subprocess.Popen:
        """Start the head node and wait until it is up; its ``ray start`` process."""
        if self.nodes:
            raise ClusterError(f"the head of {self.address} is already started")
        proc = self._start(["--head", f"--port={self.port}", "--include-dashboard=false", f"--temp-dir={self.temp}"])
        self.wait_for_nodes(1)
        return proc

    def add_worker(self) -> subprocess.Popen:
        """Start one more node joining the head and wait until the cluster counts it; its ``ray start`` process."""
        if not self.nodes:
            raise ClusterError("start_head() first: a worker joins the head")
        proc = self._start([f"--address={self.address}"])
        self.wait_for_nodes(len(self.nodes))
        return proc

    def raylet_of(self, node: subprocess.Popen) -> int:
        """The PID of the raylet under ``node`` (a ``ray start`` process of this cluster): killing it kills the node."""
        for pid in children(node.pid):
            if process_name(pid) == "raylet":
                return pid
        raise ClusterError(f"no raylet under ray start {node.pid}: {self.log_text()}")

    def wait_for_nodes(self, n: int, timeout: float | None = None) -> None:
        """Wait until ``n`` nodes are alive, asked from a separate driver process (default: ``start_timeout``)."""
        timeout = self.start_timeout if timeout is None else float(timeout)
        code = (f"import ray, time\nray.init(address={self.address!r}, logging_level='ERROR')\n"
                f"t = time.time()\nwhile sum(x['Alive'] for x in ray.nodes()) < {n}:\n"
                f"    assert time.time() - t < {timeout}, 'nodes did not come up'\n    time.sleep(0.3)\n")
        deadline = time.monotonic() + timeout
        while True:
            done = subprocess.run([sys.executable, "-c", code], env=self.env, capture_output=True, text=True,
                                  timeout=timeout)
            if done.returncode == 0:
                return
            if time.monotonic() > deadline or any(p.poll() is not None for p in self.nodes[:1]):
                raise ClusterError(f"cluster did not start: {done.stderr[-2000:]}\n{self.log_text()}")
            time.sleep(1.0)

    def log_text(self) -> str:
        """The end of every node's log, for error messages."""
        return "\n".join(f"--- {p.name}\n{p.read_text()[-1500:]}" for p in self.logs if p.exists())

    def stop(self) -> None:
        """End every node this cluster started (workers first, SIGTERM, then SIGKILL of the process group of a
        node still running after 30 s) and remove the temporary folder. Safe to call twice."""
        for proc in reversed(self.nodes):
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    proc.send_signal(signal.SIGTERM)
        for proc in reversed(self.nodes):
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)
        shutil.rmtree(self.temp, ignore_errors=True)
