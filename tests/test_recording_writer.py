"""The recording's writer process does ahead, while the run simulates, what its first file would pay for on the
command's path (hydrosim.outputs.recording.writing.warm_up, docs/recordings.md "Writing, threads and cost")."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
from pathlib import Path

from recording_support import make_trace

ROOT = Path(__file__).resolve().parents[1]

# a fresh process as the writer is: Rerun imported, warmed up or not, then one file; prints the modules imported by
# the warm-up and by the first file
_PROBE = """
import json, pickle, sys
sys.path.insert(0, {root!r})
from hydrosim.outputs.recording.writing import warm_up, write_here
trace = pickle.load(open({job!r}, "rb"))
before = set(sys.modules)
if {warm}:
    warm_up()
warmed = set(sys.modules)
write_here({out!r}, trace)
print(json.dumps({{"warm_up": sorted(warmed - before), "first_file": sorted(set(sys.modules) - warmed)}}))
"""


def _probe(tmp_path: Path, warm: bool) -> dict:
    job = tmp_path / "trace.pkl"
    job.write_bytes(pickle.dumps(make_trace(50)))
    out = tmp_path / f"{warm}.rrd"
    code = _PROBE.format(root=str(ROOT), job=str(job), warm=warm, out=str(out))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 0
    return json.loads(proc.stdout.splitlines()[-1])


def test_the_writers_warm_up_takes_every_import_of_the_first_file_ahead(tmp_path):
    cold = _probe(tmp_path, warm=False)
    warmed = _probe(tmp_path, warm=True)
    assert cold["first_file"], "a cold first file imports nothing: warm_up has become pointless"
    assert warmed["first_file"] == []  # after the warm-up the first file imports nothing more
    assert set(cold["first_file"]) <= set(warmed["warm_up"])  # what it imported, the warm-up did


def test_a_bad_input_starts_no_writer(tmp_path, capsys):
    """The writer starts once the input is validated (hydrosim/cli.py): a bad gain starts none (docs/recordings.md)."""
    from hydrosim import cli
    from hydrosim.outputs.recording import sinks

    sinks.stop_writer()  # one an earlier test of this process started
    out = tmp_path / "r"
    assert cli.main(["run", "elbow_step", "--set", "joints.elbow.gains.kpp=4", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "kpp" in err[0]
    assert sinks.writer_pid() is None and not out.exists()
