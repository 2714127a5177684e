"""Fixtures of the wec_client tests: the package from this source tree, unique deployment
prefixes, the real ``wec-estimator`` / ``wec-sim`` / ``wec-soak`` binaries and the package's scripts,
and cleanup of what they leave.

Environment:

* ``WEC_BIN_DIR``: the directory of the project's binaries (default ``<repo>/target/release``;
  ``cargo build --release --workspace --bins`` makes them).
* ``WEC_PREFIX_BASE``: the start of every deployment prefix these tests use (default
  ``wpy<pid>x``); the Rust test that runs them passes its own prefix, so its cleanup covers them.
"""

from __future__ import annotations

import ctypes
import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Dict, Iterator, List, Optional

import pytest

HERE = Path(__file__).resolve().parent
PACKAGE_DIR = HERE.parent  # examples/python: the package without installing it
REPO = PACKAGE_DIR.parent.parent
sys.path.insert(0, str(PACKAGE_DIR))

import wec_client  # noqa: E402

# The package under test must be this tree's, not an installed copy.
assert Path(wec_client.__file__).resolve().parent == PACKAGE_DIR / "wec_client", wec_client.__file__

_PREFIX_BASE = os.environ.get("WEC_PREFIX_BASE") or f"wpy{os.getpid()}x"
_COUNTER = itertools.count()

# Generous: a loaded 2-core machine.
START_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 15.0


def bin_dir() -> Path:
    """The binaries' directory (``WEC_BIN_DIR``, default ``<repo>/target/release``)."""
    return Path(os.environ.get("WEC_BIN_DIR") or REPO / "target" / "release")


def binary(name: str) -> Path:
    path = bin_dir() / name
    if not path.exists():
        pytest.fail(
            f"{path} does not exist: build the binaries (cargo build --release --workspace --bins) "
            "or point WEC_BIN_DIR at them"
        )
    return path


def prefix_files(prefix: str) -> List[Path]:
    """Files and sockets of deployment ``prefix``: ``/dev/shm/<prefix>*`` and
    ``/tmp/iceoryx2/**/<prefix>*``."""
    found = sorted(Path("/dev/shm").glob(f"{prefix}*"))
    root = Path("/tmp/iceoryx2")
    if root.is_dir():
        found += sorted(p for p in root.rglob(f"{prefix}*") if not p.is_dir())
    return found


def remove_prefix_files(prefix: str) -> None:
    """Removes the files of ``prefix`` (see :func:`prefix_files`) and the node directories
    (``/tmp/iceoryx2/nodes/<id>``) this leaves empty."""
    assert len(prefix) >= 4 and prefix != "iox2_", prefix
    dirs = set()
    for path in prefix_files(prefix):
        try:
            path.unlink()
        except FileNotFoundError:
            pass
        dirs.add(path.parent)
    nodes = Path("/tmp/iceoryx2/nodes")
    for d in dirs:
        if d.parent == nodes:
            try:
                d.rmdir()
            except OSError:  # not empty (another deployment's node) or gone
                pass


def _die_with_parent() -> None:
    """In the child: SIGTERM when the test process dies, so no daemon outlives a killed run."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


class Processes:
    """Processes a test started; logs in the test's tmp dir; stopped at teardown."""

    def __init__(self, prefix: str, logs: Path) -> None:
        self.prefix = prefix
        self.logs = logs
        self.procs: Dict[str, subprocess.Popen] = {}

    def start(self, label: str, name: str, *args: str) -> subprocess.Popen:
        """Starts binary ``name`` with ``args`` and ``--prefix <prefix>``; stderr and stdout
        go to ``<label>.log`` / ``<label>.out``."""
        return self._spawn(label, [str(binary(name)), *args, "--prefix", self.prefix])

    def start_script(self, label: str, script: str, *args: str) -> subprocess.Popen:
        """Starts ``examples/python/<script>`` with this interpreter, ``args`` and ``--prefix
        <prefix>``; logs as :meth:`start`."""
        return self._spawn(label, [sys.executable, str(PACKAGE_DIR / script), *args, "--prefix", self.prefix])

    def out(self, label: str) -> str:
        """What ``label`` wrote to stdout so far."""
        path = self.logs / f"{label}.out"
        return path.read_text(errors="replace") if path.exists() else ""

    def _spawn(self, label: str, cmd: List[str]) -> subprocess.Popen:
        err = open(self.logs / f"{label}.log", "wb")
        out = open(self.logs / f"{label}.out", "wb")
        env = dict(
            os.environ,
            RUST_LOG=os.environ.get("RUST_LOG", "info"),
            PYTHONUNBUFFERED="1",
            PYTHONDONTWRITEBYTECODE="1",
        )
        proc = subprocess.Popen(
            cmd, stdout=out, stderr=err, stdin=subprocess.DEVNULL, env=env, preexec_fn=_die_with_parent
        )
        err.close()
        out.close()
        self.procs[label] = proc
        return proc

    def log(self, label: str) -> str:
        path = self.logs / f"{label}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def wait_for_log(self, label: str, needle: str, timeout: float = START_TIMEOUT_S) -> None:
        """Waits until ``label``'s stderr contains ``needle``; fails the test with the log if
        not, or if the process exits first."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if needle in self.log(label):
                return
            if self.procs[label].poll() is not None:
                pytest.fail(
                    f"{label} exited with {self.procs[label].returncode} before logging "
                    f"{needle!r}:\n{self.log(label)}"
                )
            time.sleep(0.05)
        pytest.fail(f"{label} did not log {needle!r} within {timeout} s:\n{self.log(label)}")

    def wait(self, label: str, timeout: float) -> int:
        """Waits for ``label`` to exit; fails the test after ``timeout``."""
        try:
            return self.procs[label].wait(timeout)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{label} still runs after {timeout} s:\n{self.log(label)}")

    def stop(self, label: str, timeout: float = STOP_TIMEOUT_S) -> Optional[int]:
        """SIGTERM, then SIGKILL after ``timeout``; returns the exit code."""
        proc = self.procs[label]
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        return proc.returncode

    def stop_all(self) -> None:
        for label in list(self.procs):
            self.stop(label)


@pytest.fixture
def prefix() -> Iterator[str]:
    """A deployment prefix of its own for this test; its files are removed afterwards (and
    must all be gone then)."""
    p = f"{_PREFIX_BASE}{next(_COUNTER)}_"
    remove_prefix_files(p)
    yield p
    remove_prefix_files(p)
    left = prefix_files(p)
    assert not left, f"files of prefix {p} left after cleanup: {left}"


@pytest.fixture
def processes(prefix: str, tmp_path: Path) -> Iterator[Processes]:
    """Starts binaries under the test's prefix; stops them at teardown (before the prefix's
    files are removed)."""
    procs = Processes(prefix, tmp_path)
    yield procs
    procs.stop_all()


@pytest.fixture
def estimator(processes: Processes) -> Processes:
    """``wec-estimator --wecs 0 --filter both`` running under the test's prefix."""
    processes.start("estimator", "wec-estimator", "--wecs", "0", "--filter", "both")
    processes.wait_for_log("estimator", "estimator running")
    return processes


@pytest.fixture
def deployment(prefix: str) -> Iterator[wec_client.Deployment]:
    """A ``wec_client.Deployment`` on the test's prefix, closed at teardown."""
    with wec_client.Deployment(prefix, node_name="wec_pytest") as d:
        yield d


@pytest.fixture
def wait_until() -> Callable[[Callable[[], bool], float], bool]:
    def wait(cond: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if cond():
                return True
            time.sleep(0.02)
        return cond()

    return wait
