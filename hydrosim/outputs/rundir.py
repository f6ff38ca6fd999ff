"""Run outputs, each a pure function of the Trace: metrics.json, trace.parquet, recording.rrd.

A run directory is written whole or not at all: everything goes into a fresh temporary directory
beside the target, which then replaces the target by renames (an older run of the same name is moved
aside first and deleted once the new one is in place). Every command that writes claims its output
directory first (:func:`claim_output`: checked, locked, leftovers cleaned); see
docs/reliability.md, "Output directories".
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import math
import os
import re
import secrets
import shutil
import stat
import sys
from pathlib import Path

import numpy as np

from hydrosim.core.scenario import Scenario
from hydrosim.core.trace import Trace
from hydrosim.errors import InputError
from hydrosim.outputs.metrics import circuit_metrics, joint_metrics
from hydrosim.outputs.parquet import read_parquet, trace_table, write_parquet  # noqa: F401  (re-exported)
from hydrosim.outputs.places import MARKER, hold, refuse_protected, write_marker, written_by_hydrosim


def run_metrics(scenario: Scenario, trace: Trace, wall_time_s: float) -> dict:
    """The metrics.json document of a run (see README, "Outputs")."""
    joints = {}
    for j in scenario.joints:
        entry = {"controller": trace.controllers.get(j.name, j.controller)}
        if len(trace) >= 2:
            step = j.reference.step_info()
            entry.update(joint_metrics(trace.t, trace.col(j.name, "q"), trace.col(j.name, "ref"),
                                       trace.col(j.name, "u"), step=step))
            entry.update(observer_metrics(trace, j.name, j.nominal_plant))
        if j.name in trace.events:
            entry["actuator_events"] = dict(trace.events[j.name])
        if getattr(j, "faults", ()):
            entry["faults"] = [fault_summary(f, i, trace, j.name) for i, f in enumerate(j.faults)]
        joints[j.name] = entry
    doc = {
        "scenario": scenario.name,
        "status": trace.status,
        "duration": _time(len(trace) * (trace.t[1] - trace.t[0]) if len(trace) >= 2 else 0.0),
        "requested_duration": scenario.duration,
        "wall_time_s": float(wall_time_s),
        "samples": len(trace),
        "joints": joints,
        "warnings": list(trace.warnings),
    }
    if "circuit" in trace.events:
        doc["circuit"] = circuit_metrics(trace)
    if trace.message:
        doc["message"] = trace.message
    return _finite(_times_on_grid(doc))


def _time(x: float) -> float:
    """A time or duration (s) as the sample grid means it: 12 significant digits, so that k*dt prints as
    0.3, not 0.30000000000000004 (the grid's own rounding)."""
    return float(f"{float(x):.12g}")


def _times_on_grid(doc):
    """``doc`` with every time and duration (keys ``duration``, ``*_s``, ``t_*``) on the sample grid."""
    if isinstance(doc, dict):
        return {k: (_time(v) if isinstance(v, float) and math.isfinite(v) and (k == "duration" or k.endswith("_s")
                                                                                or k.startswith("t_"))
                    else _times_on_grid(v)) for k, v in doc.items()}
    if isinstance(doc, list):
        return [_times_on_grid(v) for v in doc]
    return doc


def fault_summary(fault, index: int, trace: Trace, joint: str) -> dict:
    """A fault of the scenario and the time it was active in the run (s), from its trace column."""
    out = fault.to_dict()
    col = trace.columns.get(f"{joint}/fault_{index}_{fault.kind}")
    if col is not None and len(trace) >= 2:
        dt = float(trace.t[1] - trace.t[0])
        active = np.nonzero(col != 0.0)[0]
        out["active_s"] = float(len(active) * dt)
        out["first_active_t"] = float(trace.t[active[0]]) if len(active) else None
    return out


def true_perturbation(trace: Trace, joint: str, J: float, B: float) -> np.ndarray:
    """The lumped perturbation torque an observer of nominal plant (J, B) estimates, N m.

    D_true = J*th'' + B*th' - u: everything in the nominal model's torque balance that the commanded
    torque u does not explain (external disturbance, gravity, coupling, model mismatch, actuator
    dynamics and limits). th'' is MuJoCo's acceleration in the step that starts at each sample.
    """
    return J * trace.col(joint, "qdd") + B * trace.col(joint, "qd") - trace.col(joint, "u")


def observer_metrics(trace: Trace, joint: str, nominal: tuple[float, float] | None) -> dict:
    """Perturbation-estimate and boundary-layer metrics of a joint whose law has an observer.

    ``perturbation``: {"estimate": the signal used (``D_hat`` or ``obs_D_hat``), "D_true_rms" and
    "D_hat_rms_error" (RMS of D_hat - D_true, see :func:`true_perturbation`), N m}. ``ctrl_in_layer`` /
    ``obs_in_layer``: the fraction of samples inside the controller's / observer's boundary layer.
    """
    signals = set(trace.signals(joint))
    out: dict = {}
    for name in ("ctrl_in_layer", "obs_in_layer"):
        if name in signals:
            out[f"{name}_fraction"] = float(np.mean(trace.col(joint, name)))
    estimate = next((s for s in ("D_hat", "obs_D_hat") if s in signals), None)
    if estimate is not None and nominal is not None:
        d_true = true_perturbation(trace, joint, *nominal)
        err = trace.col(joint, estimate) - d_true
        out["perturbation"] = {"estimate": estimate, "J": nominal[0], "B": nominal[1],
                               "D_true_rms": float(np.sqrt(np.mean(d_true**2))),
                               "D_hat_rms_error": float(np.sqrt(np.mean(err**2)))}
    return out


def finite_json(obj):
    """``obj`` with non-finite floats replaced by None, so that the JSON is standard."""
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [finite_json(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


_finite = finite_json


def write_json(path: str | Path, doc: dict) -> None:
    Path(path).write_text(json.dumps(finite_json(doc), indent=2, allow_nan=False) + "\n", encoding="utf-8")


def write_run_files(directory: Path, scenario: Scenario, trace: Trace, metrics: dict, *, record: bool) -> None:
    """scenario.toml, trace.parquet, (recording.rrd) and metrics.json into an existing ``directory``, in this
    process, from the final trace (the one way a run directory is written: see :func:`write_run`). The recording
    is sent to its writer process first and written there while this process writes the other files (unless the
    file system is short of room: then after them); it is waited for before this returns (or raises), so the
    directory is complete (or left to be removed) then."""
    sinks = None
    if record:  # the writer process (Rerun is not imported here)
        from hydrosim.outputs.recording import sinks
    path = directory / "recording.rrd"
    early = sinks is not None and sinks.room_to_write_beside(directory, trace)
    pending = sinks.begin_recording(path, trace, scenarios=scenario) if early else None
    try:
        (directory / "scenario.toml").write_text(scenario.document, encoding="utf-8")
        write_parquet(trace, directory / "trace.parquet")
    except BaseException:
        if pending is not None:
            pending.wait()  # the writer is done in the directory before it is removed; this error is the one raised
        raise
    if sinks is not None:
        pending = pending or sinks.begin_recording(path, trace, scenarios=scenario)
        metrics = dict(metrics, recording_id=pending.result())
    write_json(directory / "metrics.json", metrics)


def write_run(run_dir: str | Path, scenario: Scenario, trace: Trace, metrics: dict, *, record: bool = True) -> Path:
    """Write scenario.toml, metrics.json, trace.parquet (and recording.rrd) into ``run_dir`` atomically.

    Everything goes into a fresh temporary directory beside ``run_dir`` (:func:`atomic_directory`), which
    replaces ``run_dir`` whole once complete; on any exception, including a KeyboardInterrupt while writing,
    the temporary directory is removed and ``run_dir`` is left as it was; a write that fails (a full disk)
    keeps the outputs whole elsewhere and says where (:func:`write_whole`).
    """
    return write_whole(run_dir, lambda tmp: write_run_files(tmp, scenario, trace, metrics, record=record))


# --------------------------------------------------------------------------------------------------
# output directories: claimed (checked, locked, leftovers cleaned), then written whole


#: the scratch entries of a target NAME beside it: ``.NAME.<8 of [a-z0-9_]>.tmp`` (being written) and
#: ``.NAME.<...>.old`` (the replaced one, being deleted); also matches the names tempfile.mkdtemp gave them
_SCRATCH = re.compile(r"[a-z0-9_]{8}\.(?:tmp|old)")
#: no output under these (the kernel's and devices' trees)
_SYSTEM_TREES = (Path("/proc"), Path("/sys"), Path("/dev"))
#: the default output root of every command, relative to the working directory
OUTPUT_ROOT = Path("runs")
#: real target path -> the claim this process holds on it (atomic_directory reuses it)
_HELD: dict[Path, _Claim] = {}


class _Claim:
    """An output directory this process holds: ``real`` (every symlink resolved) is where it is written,
    ``shown`` how the user named it, ``tmp`` the temporary directory made for it (atomic mode)."""

    def __init__(self, real: Path, shown: str, source: str, log=None):
        self.real, self.shown, self.source = real, shown, source
        self.log = log if log is not None else _stderr
        self.tmp: Path | None = None
        self.lock_fd: int | None = None

    @property
    def lock_path(self) -> Path:
        return self.real.parent / f".{self.real.name}.lock"

    def scratch(self, kind: str) -> Path:
        """A fresh name ``.NAME.<8 hex>.<kind>`` beside the target (not created)."""
        while True:
            path = self.real.parent / f".{self.real.name}.{secrets.token_hex(4)}.{kind}"
            if not os.path.lexists(path):
                return path

    def new_tmp(self) -> Path:
        while True:
            path = self.scratch("tmp")
            try:
                os.mkdir(path, 0o755)
                return path
            except FileExistsError:
                continue
            except OSError as exc:
                raise _unwritable(self.source, self.shown, exc) from None

    @contextlib.contextmanager
    def atomic(self):
        """Yield a temporary directory (the one reserved at the claim, if unused) that replaces the target
        whole on success; on any exception it is removed and the target is left as it was."""
        tmp, self.tmp = self.tmp, None
        if tmp is None or not tmp.is_dir() or any(tmp.iterdir()):
            tmp = self.new_tmp()
        try:
            yield tmp
            write_marker(tmp)
        except OSError as exc:  # a full disk, a read-only place: one line (the caller may keep them elsewhere)
            _remove(tmp)
            raise OutputWriteError(self.source, self.shown, f"cannot write the outputs "
                                   f"({(exc.strerror or str(exc))}{f': {exc.filename}' if exc.filename else ''})",
                                   kept=None) from None
        except BaseException:
            _remove(tmp)
            raise
        _replace_dir(tmp, self.real, self)


class OutputWriteError(InputError):
    """Outputs that could not be written or put in place (a full disk, a mount point, a place that refuses a
    rename): one line and exit 2, like bad input (the place is the user's to change). ``kept``: where the
    outputs were kept whole instead (said on the line), or None."""

    def __init__(self, source: str, shown: str, expected: str, kept: Path | None):
        self.kept = kept
        self.detail = expected
        if kept is not None:
            expected += f"; the outputs are kept whole in {kept}/ ({shown} left as it was)"
        super().__init__(source, shown, expected)


def _check_replaceable(claim: _Claim) -> None:
    """``--force`` onto an existing non-empty directory: it must be hydrosim's (its marker) and hold no mount
    point (the deletion would reach into another file system); else InputError saying why."""
    real = claim.real
    if not written_by_hydrosim(real):
        raise InputError(claim.source, claim.shown, f"--force replaces only a directory hydrosim wrote (it holds "
                                                    f"{MARKER}); this one does not: choose another --out, or delete "
                                                    "it yourself if it is to go")
    dev = os.stat(real).st_dev
    for top, dirs, _files in os.walk(real):
        for d in dirs:
            path = os.path.join(top, d)
            with contextlib.suppress(OSError):
                if os.lstat(path).st_dev != dev or os.path.ismount(path):
                    raise InputError(claim.source, claim.shown, f"--force would delete a directory holding a mount "
                                                                f"point ({path}): unmount it first")


def keep_elsewhere(name: str, write) -> tuple[Path | None, str]:
    """Write outputs whole into a fresh directory of the system's temporary directory (the outputs of a run
    whose own place failed): ``write(directory)`` fills it. (the directory, "") or (None, why it failed)."""
    import tempfile

    try:
        kept = Path(tempfile.mkdtemp(prefix=f"hydrosim-kept-{name}-"))
    except OSError as exc:
        return None, exc.strerror or str(exc)
    try:
        write(kept)
        write_marker(kept)
    except OSError as exc:
        _remove(kept)
        return None, exc.strerror or str(exc)
    return kept, ""


def write_whole(target: str | Path, write) -> Path:
    """``write(directory)`` into a temporary directory that replaces ``target`` whole (:func:`atomic_directory`);
    if that fails (a full disk, a mount point), the outputs are written again into a fresh directory of the
    system's temporary directory and :class:`OutputWriteError` names it (or says they could not be kept)."""
    try:
        with atomic_directory(target) as tmp:
            write(tmp)
    except OutputWriteError as exc:
        if exc.kept is not None:  # written, but not put in place: kept beside it
            raise
        kept, why = keep_elsewhere(Path(target).name or "outputs", write)
        if kept is None:
            raise OutputWriteError(exc.source, exc.key, f"{exc.detail}; they could not be kept elsewhere either "
                                                        f"({why})", kept=None) from None
        raise OutputWriteError(exc.source, exc.key, exc.detail, kept=kept) from None
    return Path(target)


def _unwritable(source: str, shown: str, exc: OSError) -> InputError:
    where = f": {exc.filename}" if exc.filename else ""
    return InputError(source, shown, f"expected a writable place, but {(exc.strerror or str(exc)).lower()}{where}")


def _is_within(path: Path, tree: Path) -> bool:
    return path == tree or path.is_relative_to(tree)


def check_output_path(path: str | Path, source: str = "--out") -> Path:
    """The real path (every symlink resolved) of an output directory ``path``, or :class:`InputError`
    (``source``: ``path`` and what was expected) for a place no command writes: the root ``/``, anything
    under /proc, /sys or /dev, a device or file that is there, the home directory, the working directory,
    the output root ``runs/`` or a parent of any of these, a name starting with '.' (hydrosim's own lock and
    temporary entries are hidden). Nothing is created."""
    shown = str(path)
    if not shown or "\0" in shown:
        raise InputError(source, shown, "expected a directory path")
    lexical = Path(os.path.abspath(path))
    try:
        real = Path(os.path.realpath(path, strict=False))
    except OSError as exc:  # a symlink loop
        raise _unwritable(source, shown, exc) from None
    for p in (lexical, real):
        if p == Path(p.anchor):
            raise InputError(source, shown, "expected a directory of its own, not the root /")
        for tree in _SYSTEM_TREES:
            if _is_within(p, tree):
                raise InputError(source, shown, f"expected a place outside {', '.join(map(str, _SYSTEM_TREES))}, "
                                                f"but it is under {tree}")
    try:
        st = os.stat(real)
    except FileNotFoundError:
        st = None
    except NotADirectoryError:
        raise InputError(source, shown, "expected a writable place, but a parent is a file") from None
    except OSError as exc:
        raise _unwritable(source, shown, exc) from None
    if st is not None and (stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)):
        raise InputError(source, shown, "expected a directory path, but a device is there")
    if st is not None and not stat.S_ISDIR(st.st_mode):
        raise InputError(source, shown, "expected a directory path, but a file is there")
    if st is not None and os.path.ismount(real):
        raise InputError(source, shown, "expected a directory of its own, but it is a mount point (a mounted file "
                                        "system cannot be replaced by renames): choose a directory inside it")
    places = [(Path.cwd().resolve(), "the working directory"), ((Path.cwd() / OUTPUT_ROOT).resolve(),
                                                                 f"the output root {OUTPUT_ROOT}/")]
    with contextlib.suppress(RuntimeError, KeyError):  # no home directory known
        places.append((Path.home().resolve(), "the home directory"))
    for place, what in places:
        if _is_within(place, real):
            kind = what if place == real else f"a parent of {what} ({place})"
            raise InputError(source, shown, f"expected a directory of its own, not {kind}")
    for p in (lexical, real):
        refuse_protected(p, source, shown)
    if real.name.startswith("."):
        raise InputError(source, shown, "expected a name that does not start with '.' (hidden names beside an "
                                        "output are hydrosim's lock and temporary entries)")
    return real


def _lock(claim: _Claim) -> None:
    """Take the advisory lock ``.NAME.lock`` beside the target (flock: released by the OS when the process
    ends, also on a crash), or InputError if another process holds it."""
    path = claim.lock_path
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            raise _unwritable(claim.source, claim.shown, exc) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                os.close(fd)
                raise _unwritable(claim.source, claim.shown, exc) from None
            try:
                pid = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
            finally:
                os.close(fd)
            who = f"process {pid}" if pid.isdigit() else "process"
            raise InputError(claim.source, claim.shown, f"expected a place no other command is writing, but hydrosim "
                                                        f"{who} is writing there; wait for it or choose another "
                                                        "--out") from None
        try:  # the file may have been unlinked by its last holder between open and flock: then retry
            same = os.stat(path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
    claim.lock_fd = fd


def _unlock(claim: _Claim) -> None:
    if claim.lock_fd is None:
        return
    with contextlib.suppress(OSError):  # unlinked while held: the next writer makes a fresh one
        if os.stat(claim.lock_path, follow_symlinks=False).st_ino == os.fstat(claim.lock_fd).st_ino:
            os.unlink(claim.lock_path)
    os.close(claim.lock_fd)
    claim.lock_fd = None


def _clean_leftovers(claim: _Claim, log) -> int:
    """Remove ``.NAME.*.tmp`` / ``.NAME.*.old`` beside the target (the lock is held: no writer of NAME is
    running, so they are an interrupted one's); report their number in one line."""
    prefix = f".{claim.real.name}."
    found = []
    with os.scandir(claim.real.parent) as entries:
        for e in entries:
            if e.name.startswith(prefix) and _SCRATCH.fullmatch(e.name[len(prefix):]):
                found.append(Path(e.path))
    for path in found:
        _remove(path)
    if found:
        n = len(found)
        log(f"removed {n} leftover temporary director{'y' if n == 1 else 'ies'} of an interrupted earlier run "
            f"(beside {claim.shown})")
    return len(found)


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


@contextlib.contextmanager
def claim_output(path: str | Path, *, force: bool, resume: bool = False, in_place: bool = False,
                 source: str = "--out", log=_stderr):
    """Claim the output directory ``path`` for the whole of a command; yields the claim.

    In order, before anything runs: the path is checked (:func:`check_output_path`), its parent made, the
    lock ``.NAME.lock`` beside it taken (another process holding it: InputError naming the place), an
    existing non-empty directory refused unless ``force`` (or ``resume``), the leftovers of an interrupted
    earlier writer (``.NAME.*.tmp``, ``.NAME.*.old``) removed and reported through ``log``. A symlink is
    followed: the directory it points to is the one written (and replaced), the link stays.

    Atomic mode (default): a temporary directory ``.NAME.<hex>.tmp`` is reserved beside the target now, and
    :func:`atomic_directory` on the same path in this process writes there and replaces the target whole on
    success (the old one deleted then); at the end of the claim the temporary directory, if still there,
    is removed. ``in_place`` (a sweep, which writes as it goes so that ``--resume`` continues it): the
    target is used as it is with ``resume``, or deleted first with ``force``, and made if missing. At the
    end the lock is released and its file removed: nothing hidden is left beside the target.
    """
    real = check_output_path(path, source)
    if real in _HELD:
        raise InputError(source, str(path), "expected a place no other command is writing, but this command is "
                                            "already writing there")
    claim = _Claim(real, str(path), source, log)
    try:
        real.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise InputError(source, str(path), f"expected a writable place, but a parent is a file: {real.parent}"
                         ) from None
    except OSError as exc:
        raise _unwritable(source, str(path), exc) from None
    if not os.access(real.parent, os.W_OK | os.X_OK):
        raise InputError(source, str(path), f"expected a writable place, but {real.parent} is not writable")
    _lock(claim)
    _HELD[real] = claim
    try:
        if real.is_dir() and any(real.iterdir()):
            if not (force or resume):
                also = " (or --resume to continue it)" if in_place else ""
                raise InputError(source, str(path), "the directory exists; choose another --out or pass --force to "
                                                    f"replace it{also}")
            if not resume:
                _check_replaceable(claim)
        _clean_leftovers(claim, log)
        if in_place:
            if force and not resume and real.is_dir():
                old = claim.scratch("old")
                os.replace(real, old)
                _delete_replaced(old, claim)
            real.mkdir(exist_ok=True)
            write_marker(real)
        else:
            claim.tmp = claim.new_tmp()
        yield claim
    finally:
        if claim.tmp is not None:
            _remove(claim.tmp)
        del _HELD[real]
        _unlock(claim)


def claim_for_command(out: str | Path, force: bool) -> None:
    """Claim the output directory ``out`` (:func:`claim_output`) for the rest of the running command: released
    when the command line's ``main`` returns (:func:`hydrosim.outputs.places.command_scope`)."""
    hold(claim_output(out, force=force))


@contextlib.contextmanager
def atomic_directory(target: str | Path):
    """Yield a temporary directory beside ``target``; on success it replaces ``target`` whole, on any
    exception it is removed and ``target`` is left as it was. Under a :func:`claim_output` of ``target``
    held by this process, that claim's; else ``target`` is claimed for the time of the write, replacing an
    existing one (the library's behaviour: ``force``)."""
    try:
        claim = _HELD.get(Path(os.path.realpath(target)))
    except OSError:
        claim = None
    if claim is not None:
        with claim.atomic() as tmp:
            yield tmp
        return
    with claim_output(target, force=True) as claim, claim.atomic() as tmp:
        yield tmp


def _replace_dir(new: Path, target: Path, claim: _Claim) -> None:
    """Put the directory ``new`` at ``target`` (a real path, no symlink) by renames; an existing ``target``
    is moved aside to ``.NAME.<hex>.old`` first and deleted once ``new`` is in place. A rename that fails (a
    mount point, a place that refuses it) keeps ``new`` under a visible name and raises OutputWriteError
    naming it; a replaced directory that cannot be deleted is kept under a visible name, said in one line."""
    old = None
    try:
        if os.path.lexists(target):
            old = claim.scratch("old")
            os.replace(target, old)
        try:
            os.replace(new, target)
        except BaseException:
            if old is not None:
                os.replace(old, target)
            raise
    except OSError as exc:
        kept = _visible(new, target, "new")
        raise OutputWriteError(claim.source, claim.shown, f"cannot put the outputs in place "
                                                          f"({exc.strerror or exc})", kept=kept) from None
    if old is not None:
        _delete_replaced(old, claim)


def _visible(path: Path, target: Path, kind: str) -> Path:
    """``path`` (a hidden scratch entry beside ``target``) renamed ``NAME.<kind>-<hex>`` (visible); itself if
    that rename fails."""
    for _ in range(100):
        name = target.parent / f"{target.name}.{kind}-{secrets.token_hex(4)}"
        if not os.path.lexists(name):
            try:
                os.rename(path, name)
                return name
            except OSError:
                break
    return path


def _delete_replaced(old: Path, claim: _Claim) -> None:
    """Delete the replaced directory ``old``; what cannot be deleted is kept visibly, said in one line."""
    _remove(old)
    if os.path.lexists(old):
        kept = _visible(old, claim.real, "replaced")
        claim.log(f"warning: {claim.shown}: the directory it replaced could not be deleted entirely (e.g. a file "
                  f"marked immutable); what is left of it is in {kept}: delete it yourself")


def _remove(path: Path) -> None:
    """Delete a file or a directory tree, making read-only directories of it writable on the way."""
    def retry(func, p, _exc):
        with contextlib.suppress(OSError):
            os.chmod(os.path.dirname(p), 0o700)
            func(p)

    if os.path.isdir(path) and not os.path.islink(path):
        dev = os.lstat(path).st_dev
        for top, dirs, _files in os.walk(path):  # never into another file system (a mount point inside)
            if any(os.path.ismount(os.path.join(top, d)) or os.lstat(os.path.join(top, d)).st_dev != dev
                   for d in dirs):
                return
        shutil.rmtree(path, onerror=retry)
    else:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
