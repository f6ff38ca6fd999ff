"""The recording's writer forked from the command (hydrosim.outputs.recording.forking; docs/recordings.md "Writing,
threads and cost"): the same recording as a writer started as a fresh interpreter, no process left behind, nothing
imported from the current directory, and no fork where another thread could hold a lock."""

from __future__ import annotations

import collections
import json
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

import pyarrow as pa
import pytest
from recording_support import rrd_reader

ROOT = Path(__file__).resolve().parents[1]

# the command line in a fresh process, its writer forked or (``fresh``) started as a fresh interpreter; prints
# whether it forked, why not, and the writer's pid while the command still runs
_COMMAND = """
import json, sys
sys.path.insert(0, {root!r})
if {cwd_first}:
    sys.path.insert(0, "")  # as `python -c` without PYTHONSAFEPATH: the current directory first
from hydrosim.outputs.recording import forking, sinks
seen = {{}}
real = forking.fork_writer
def spy(serve):
    seen["refusal"] = forking.fork_refusal()
    w = None if {fresh} else real(serve)
    seen["forked"] = w is not None
    return w
forking.fork_writer = spy
from hydrosim.cli import main
code = main({argv!r})
seen["pid"] = sinks.writer_pid()
print("PROBE " + json.dumps(seen), file=sys.stderr)
sys.exit(code)
"""


def _command(argv: list[str], *, fresh: bool = False, cwd: Path = ROOT, cwd_first: bool = False) -> dict:
    code = _COMMAND.format(root=str(ROOT), fresh=fresh, argv=argv, cwd_first=cwd_first)
    env = {**os.environ, "PYTHONSAFEPATH": "1"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(next(line[6:] for line in proc.stderr.splitlines() if line.startswith("PROBE ")))


_UUID = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")
#: what differs between two writes of one run: when it was written (the blueprint's ids are uuids, replaced)
_WHEN = {"log_time", "RecordingInfo:start_time", "rerun.controls.RowId"}


def _content(path: Path) -> dict[str, dict[tuple[str, str], list[str]]]:
    """The file's data and blueprint stores: (entity, column) -> the sorted rows, every value, uuids as ``<id>``."""
    reader = rrd_reader(path)
    out = {}
    for kind, store in (("data", None), *(("blueprint", s) for s in reader.blueprints())):
        rows = collections.defaultdict(list)
        for chunk in reader.stream() if store is None else reader.stream(store=store):
            batch = chunk.to_record_batch()
            entity = _UUID.sub("<id>", chunk.entity_path)
            for name in batch.schema.names:
                if name in _WHEN:
                    continue
                col = batch.column(name)
                if pa.types.is_timestamp(col.type) or pa.types.is_duration(col.type):
                    col = col.cast(pa.int64())
                if re.search(r"fixed_size_list<item: uint8[^>]*>\[16\]", str(col.type)):  # uuids as bytes
                    rows[(entity, name)].append(f"<ids: {len(col)}>")
                    continue
                rows[(entity, name)].append(_UUID.sub("<id>", repr(col.to_pylist())))
        out.setdefault(kind, collections.defaultdict(list))
        for key, values in rows.items():
            out[kind][key].extend(values)
    return {kind: {k: sorted(v) for k, v in d.items()} for kind, d in out.items()}


def _gone(pid: int) -> bool:
    return not os.path.exists(f"/proc/{pid}")


@pytest.mark.slow  # two whole commands in fresh processes: make test, not make check
def test_the_command_forks_its_writer_and_writes_the_same_recording(tmp_path):
    forked = _command(["run", "elbow_step", "--out", str(tmp_path / "forked")])
    fresh = _command(["run", "elbow_step", "--out", str(tmp_path / "fresh")], fresh=True)
    assert forked == {"refusal": None, "forked": True, "pid": forked["pid"]} and forked["pid"]
    assert fresh["forked"] is False and fresh["pid"]
    assert _gone(forked["pid"]) and _gone(fresh["pid"])  # the command waited for its writer: nothing left
    a, b = _content(tmp_path / "forked" / "recording.rrd"), _content(tmp_path / "fresh" / "recording.rrd")
    assert set(a) == {"data", "blueprint"} == set(b)
    assert len(a["data"]) > 100  # entities x components: a whole recording
    assert sum(map(len, a["blueprint"].values())) > 100  # the blueprint's rows
    assert a == b  # the same entities, components, values and blueprint


@pytest.mark.slow  # a whole command in a fresh process
def test_the_forked_writer_imports_nothing_from_the_current_directory(tmp_path):
    """The command's sys.path starts with the current directory (as `python -c` without PYTHONSAFEPATH) holding a
    `rerun.py`: the writer, which imports Rerun after the fork, does not import it."""
    marker = tmp_path / "imported"
    (tmp_path / "rerun.py").write_text(f"open({str(marker)!r}, 'w').close()\nraise ImportError('not Rerun')\n")
    seen = _command(["run", "elbow_step", "--out", str(tmp_path / "r")], cwd=tmp_path, cwd_first=True)
    assert seen["forked"] is True and _gone(seen["pid"])
    assert not marker.exists()
    assert (tmp_path / "r" / "recording.rrd").stat().st_size > 100_000


# a fresh process: a writer forked with a stand-in serve (reads its stdin to the end, replies, leaves)
_FORK = """
import os, subprocess, sys, threading
sys.path.insert(0, {root!r})
from hydrosim.outputs.recording import forking
def serve():
    data = sys.stdin.buffer.read()
    os.write(1, b"session %d, got %d" % (os.getsid(0), len(data)))
    os._exit(0)
assert forking.fork_refusal() is None
w = forking.fork_writer(serve)
assert isinstance(w, forking.ForkedWriter) and w.poll() is None
try:
    w.wait(timeout=0.2)
    raise AssertionError("ended with its stdin open")
except subprocess.TimeoutExpired:
    pass
w.stdin.write(b"12345")
w.stdin.close()
assert w.wait(timeout=30) == 0 and w.poll() == 0
assert w.stdout.read() == b"session %d, got 5" % w.pid  # a session of its own, and what was sent
k = forking.fork_writer(lambda: threading.Event().wait())  # idles until killed
k.kill()
assert k.wait(timeout=30) == -9
print("ok")
"""


def test_a_forked_writer_is_waited_for_and_killed_like_a_process():
    proc = subprocess.run([sys.executable, "-c", _FORK.format(root=str(ROOT))], capture_output=True, text=True,
                          timeout=120, env={**os.environ, "PYTHONSAFEPATH": "1"})
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_no_fork_with_rerun_loaded_or_another_thread():
    import rerun  # noqa: F401  (its native threads)

    from hydrosim.outputs.recording import forking

    assert "rerun" in (forking.fork_refusal() or "") or "Python threads" in (forking.fork_refusal() or "")
    assert forking.fork_writer(lambda: os._exit(0)) is None
    stop = threading.Event()
    t = threading.Thread(target=stop.wait, name="not-ours")
    t.start()
    try:
        refusal = forking.fork_refusal()
        assert refusal is not None and "not-ours" in refusal
    finally:
        stop.set()
        t.join()
