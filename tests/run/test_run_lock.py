"""One process writes a run directory at a time (io.run_directory.RunLock): a second `warp-sph run` into
a directory another live process holds is refused with exit code 2 naming that process, before it
removes or writes anything; the lock of a process that died is taken over."""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from warp_sph.cli import main
from warp_sph.io.run_directory import LOCK_NAME, RunDirectoryBusyError, RunLock

REPO = Path(__file__).resolve().parents[2]
SOD = str(REPO / "configs" / "sod.toml")
SOD_ARGS = ["--set", "scene.resolution=100", "--set", "time.t_end=0.02", "--set", "output.interval=0.005"]


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()

HOLD = """
import sys, time
from warp_sph.io.run_directory import RunLock
RunLock(sys.argv[1]).acquire()
print("locked", flush=True)
time.sleep(120)
"""


def hold_lock(path: Path) -> subprocess.Popen:
    """A live second process holding the lock of `path` (as a running `warp-sph run` does)."""
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(path)], stdout=subprocess.PIPE, text=True,
                            cwd=REPO)
    assert proc.stdout.readline().strip() == "locked"
    return proc


def test_a_second_writer_is_refused_and_a_dead_holders_lock_is_taken_over(tmp_path):
    out = tmp_path / "busy"
    rc, _, _ = run_cli("run", SOD, *SOD_ARGS, "--out", str(out), "--max-steps", "3", "--quiet")
    assert rc == 0 and not (out / LOCK_NAME).exists()  # released at the end of the run
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    metadata = (out / "metadata.json").read_text()
    holder = hold_lock(out)
    try:
        for extra in (["--out", str(out), "--overwrite", "--max-steps", "5"],
                      ["--resume", str(out), "--max-steps", "5"]):
            config = str(out / "config.toml") if "--resume" in extra else SOD
            rc, _, err = run_cli("run", config, *SOD_ARGS, *extra, "--quiet")
            assert rc == 2, err
            assert f"is in use by another warp-sph process (pid {holder.pid} on host" in err
            # Nothing of the other run's output was touched.
            assert sorted(p.relative_to(out) for p in out.rglob("*")) == sorted(before + [Path(LOCK_NAME)])
            assert (out / "metadata.json").read_text() == metadata
    finally:
        holder.kill()
        holder.wait()
    # The holder died: its lock file is still there, but the kernel dropped the lock.
    assert json.loads((out / LOCK_NAME).read_text())["pid"] == holder.pid
    rc, _, err = run_cli("run", SOD, *SOD_ARGS, "--out", str(out), "--overwrite", "--max-steps", "3", "--quiet")
    assert rc == 0, err
    assert json.loads((out / "metadata.json").read_text())["pid"] == os.getpid()


def test_run_lock_in_one_process(tmp_path):
    """A fresh directory made only for the lock is removed again with it (a set-up that failed leaves
    nothing); the lock file names the holder."""
    path = tmp_path / "new"
    lock = RunLock(path).acquire()
    assert json.loads((path / LOCK_NAME).read_text())["pid"] == os.getpid()
    with pytest.raises(RunDirectoryBusyError, match=f"pid {os.getpid()}"):
        RunLock(path).acquire()  # a second open file description conflicts like another process
    lock.release()
    assert not path.exists()
