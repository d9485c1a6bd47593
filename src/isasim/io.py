"""Writing output files: the exists / ``force`` check before any work, atomic writes, JSON.

Every file isasim writes (``isasim run --out``, ``isasim reproduce``, :meth:`Result.save
<isasim.Result.save>`, the HTML report) goes through :func:`write_files`, and a command
calls :func:`check_outputs` for all of its files before it starts any work:

* nothing that exists is overwritten unless ``force`` is true (the message says
  ``use --force, or force=True in Python``);
* each file is first written to a hidden temporary name beside it (``.NAME.PID.tmp``)
  and renamed into place once every file of the call is written, so a failure leaves
  no half-written file;
* an operating-system error (unwritable folder, full disk) is an
  :class:`~isasim.errors.InputError` naming the path.

A command that writes a whole directory (``isasim run --out``, ``isasim reproduce``,
:meth:`Result.save <isasim.Result.save>`) checks it with :func:`check_output_dir` before any
work and writes it through :func:`staged_directory`: everything goes into a hidden
temporary sibling (``.NAME.isasim-PID-XXXXXXXX``) that is renamed into place once complete,
so the directory is either absent, the previous complete output or the new one, also
after a Ctrl-C (:mod:`isasim.interrupts`); ``force`` replaces the previous one at the end,
as a whole (no old figure stays beside the new ones), and only if it holds nothing but
what isasim writes, in its folders too (:data:`OUTPUT_ENTRIES`, :func:`foreign_entry`).

A process killed outright (SIGKILL, a power cut) cannot clean up: its siblings stay.
The next :func:`check_output_dir` in the same folder sweeps them (:func:`sweep_stale`): a
sibling whose name is isasim's (``.NAME.isasim-PID-[old-|probe-]XXXXXXXX``), whose process
``PID`` is gone (or that is older than :data:`STALE_AGE_S`, so its PID may have been reused),
and that holds only what isasim writes, is removed; if it is a replaced output set aside by
a swap that was cut short (``-old-``, holding ``previous``) and ``NAME`` is absent, the
previous output is put back instead of lost.  Anything else is left alone.

A file's content is a ``dict`` or ``list`` (JSON, see :func:`json_text`), a ``str``
(UTF-8 text), ``bytes``, or a function that writes the file at the path it is given
(e.g. a Parquet table).
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import re
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from . import interrupts
from .errors import InputError

#: What isasim writes at the top of an output directory (a saved run, a reproduce job): with
#: ``force``, :func:`staged_directory` replaces a directory that holds nothing else, below its top
#: included (:func:`foreign_entry`).
OUTPUT_ENTRIES = frozenset({"summary.json", "timeseries.parquet", "result.json", "figures", "runs", "report.html",
                            "map.json", "optimal.json"})
#: The folders among :data:`OUTPUT_ENTRIES` and what each holds (a kind of :func:`foreign_entry`).
OUTPUT_FOLDERS = {"figures": "figures", "runs": "runs"}
#: The files of a ``figures`` folder.
FIGURE_SUFFIXES = (".png", ".svg")
#: The hidden file :func:`write_files` writes before renaming it into place (``.NAME.PID.tmp``).
TMP_NAME = re.compile(r"\..+\.[0-9]+\.tmp")


#: A staging sibling's name: ``.NAME.isasim-PID-XXXXXXXX`` (tempfile's 8-character suffix), with
#: ``old-`` for a replaced output being removed, ``probe-`` for the writability test.
STAGING_NAME = re.compile(r"^\.(?P<name>.+)\.isasim-(?P<pid>[0-9]+)-(?:(?P<kind>old|probe)-)?[a-z0-9_]{8}$")
#: A staging sibling older than this [s] is stale even if a process with its PID runs (the PID was
#: reused: no isasim job takes a day; reproduce takes minutes).
STALE_AGE_S = 24 * 3600.0


def jsonable(obj, allow_nan: bool = False):
    """``obj`` with numpy scalars/arrays and paths turned into plain Python values.

    A non-finite float becomes None unless ``allow_nan`` is true.
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v, allow_nan) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [jsonable(v, allow_nan) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not allow_nan and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def json_text(obj, allow_nan: bool = False) -> str:
    """``obj`` as indented JSON text (see :func:`jsonable`), newline-terminated.

    With ``allow_nan`` a non-finite float is written as ``NaN`` / ``Infinity`` (read back
    by Python's :mod:`json`, but not strict JSON); without it as ``null``.
    """
    return json.dumps(jsonable(obj, allow_nan), indent=2, allow_nan=allow_nan) + "\n"


def read_json(path):
    """The parsed content of a JSON file; :class:`InputError` naming the file if it cannot be read."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{path}: cannot read ({exc})") from None


def saved_directory(directory, expected: str) -> Path:
    """``directory`` as a Path; :class:`InputError` unless it is an existing directory
    (``expected``: what it should be, for the message when it is a file)."""
    d = Path(directory)
    if d.is_file():
        raise InputError(f"{d}: is a file; expected {expected}")
    if not d.is_dir():
        raise InputError(f"{d}: no such directory")
    return d


def check_outputs(out_dir, names, force=False) -> None:
    """Raise :class:`InputError` unless ``names`` can be written into ``out_dir``.

    ``names`` are paths relative to ``out_dir`` (``"figures/fig09_speed.png"``); missing
    folders count as creatable when their nearest existing parent is a writable folder.
    Creates nothing.  Without ``force`` an existing file is an error.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a directory")
    for name in names:
        path = out / name
        if path.is_dir():
            raise InputError(f"{path}: is a directory")
        if not force and os.path.lexists(path):
            raise InputError(f"{path}: already exists (use --force, or force=True in Python, to overwrite)")
    for folder in sorted({out} | {(out / name).parent for name in names}):
        _check_folder(folder)


def _check_folder(folder: Path) -> None:
    """``folder`` is a writable directory, or can be created in its nearest existing parent."""
    if folder.is_dir():
        if not os.access(folder, os.W_OK | os.X_OK):
            raise InputError(f"{folder}: directory is not writable")
        return
    if folder.exists():
        raise InputError(f"{folder}: exists and is not a directory")
    parent = _existing_parent(folder)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{folder}: cannot create directory: {parent} is not writable")


def write_files(out_dir, files: dict, force=False) -> list[Path]:
    """Write ``files`` (name relative to ``out_dir`` -> content, see the module) and return the paths.

    Folders are created as needed.  Without ``force`` an existing file is an
    :class:`InputError` and nothing is written.
    """
    out = Path(out_dir)
    staged = []
    try:
        for name, content in files.items():
            path = out / name
            if not force and os.path.lexists(path):
                raise InputError(f"{path}: already exists (use --force, or force=True in Python, to overwrite)")
            _mkdir(path.parent)
            tmp = path.parent / f".{path.name}.{os.getpid()}.tmp"
            staged.append(tmp)
            try:
                _write(tmp, content)
            except OSError as exc:
                raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
        written = []
        for tmp, name in zip(staged, files):
            try:
                os.replace(tmp, out / name)
            except OSError as exc:
                raise InputError(f"{out / name}: cannot write ({exc.strerror or exc})") from None
            written.append(out / name)
        return written
    finally:
        for tmp in staged:
            if os.path.exists(tmp):
                os.unlink(tmp)


def _existing_parent(folder: Path) -> Path:
    """The nearest existing ancestor of ``folder``; :class:`InputError` if it is not a directory."""
    parent = folder.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{folder}: cannot create directory: {parent} is not a directory")
    return parent


def check_output_dir(out_dir, names=(), force=False, holds="output") -> None:
    """Raise :class:`InputError` unless :func:`staged_directory` can write ``out_dir`` as a whole.

    First sweeps the stale staging siblings of ``out_dir``'s folder (:func:`sweep_stale`).
    ``out_dir`` must be new, an empty directory, or (with ``force``) one that holds nothing, at
    any depth, but what isasim writes into a folder of the kind ``holds`` (:func:`foreign_entry`:
    ``"output"``, or ``"figures"`` for ``isasim plot``'s figures folder); ``names``
    (what the command writes, in order) choose the file the "already exists" message names.  The folder the staging directory goes into is tested
    by creating and removing a directory in it (``os.access`` says yes to root on /proc).
    """
    out = Path(out_dir)
    if out.absolute().parent.is_dir():
        sweep_stale(out.absolute().parent)          # what a killed isasim left there (module docstring)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a directory")
    if out.is_dir():
        try:
            entries = sorted(os.listdir(out))
        except OSError as exc:
            raise InputError(f"{out}: cannot read ({exc.strerror or exc})") from None
        cwd = Path.cwd().resolve()
        if out.resolve() == cwd or out.resolve() in cwd.parents:
            raise InputError(f"{out}: is the current directory or holds it; give a directory for the outputs")
        _refuse_foreign(out, holds)
        if entries and not force:
            first = next((n for n in names if os.path.lexists(out / n)), entries[0])
            raise InputError(f"{out / first}: already exists (use --force, or force=True in Python, to replace "
                             f"{out} as a whole)")
    parent = _existing_parent(out)
    try:
        os.rmdir(tempfile.mkdtemp(prefix=f".{out.name}.isasim-{os.getpid()}-probe-", dir=parent))
    except OSError as exc:
        raise InputError(f"{out}: cannot write into {parent} ({exc.strerror or exc})") from None


def foreign_entry(directory, holds="output", tmp_files=False) -> str | None:
    """The first entry below ``directory`` (depth first, in sorted order; its path relative to
    ``directory``, '/'-separated) that isasim does not write into a folder of the kind ``holds``, or None.

    ``"output"``: an output directory (a saved run, a map, an optimum, a reproduce job):
    :data:`OUTPUT_ENTRIES`, of which ``figures/`` (``"figures"``) holds only figure files
    (:data:`FIGURE_SUFFIXES`) and ``runs/`` (``"runs"``) only folders, each a saved run, itself an
    ``"output"`` (isasim may have written any output there, e.g. ``isasim plot DIR/runs/isa``'s figures).
    ``"staging"``: a staging sibling (an output or a figures folder); ``"old"``: a ``-old-`` one
    (``previous``, a staging's content); ``"probe"``: nothing.  A link, a file where isasim writes a
    folder and a folder where it writes a file are foreign; ``tmp_files``: :data:`TMP_NAME` files are
    not (what a killed :func:`write_files` left).  An unreadable folder raises :class:`OSError`.
    """
    with os.scandir(directory) as it:
        entries = sorted(it, key=lambda entry: entry.name)
    for entry in entries:
        if tmp_files and TMP_NAME.fullmatch(entry.name) and entry.is_file(follow_symlinks=False):
            continue
        kind = _kind_of(holds, entry.name)
        if kind == "file":
            if not entry.is_file(follow_symlinks=False):
                return entry.name
        elif kind is None or not entry.is_dir(follow_symlinks=False):
            return entry.name
        else:
            below = foreign_entry(entry.path, kind, tmp_files)
            if below is not None:
                return f"{entry.name}/{below}"
    return None


def _kind_of(holds: str, name: str) -> str | None:
    """What isasim writes as ``name`` into a folder of the kind ``holds`` (:func:`foreign_entry`):
    ``"file"``, the kind of a folder, or None (nothing of isasim's has that name there)."""
    if holds == "output":
        return OUTPUT_FOLDERS.get(name, "file" if name in OUTPUT_ENTRIES else None)
    if holds == "figures":
        return "file" if name.endswith(FIGURE_SUFFIXES) else None
    if holds == "runs":
        return "output"
    if holds == "staging":
        return _kind_of("output", name) or _kind_of("figures", name)
    if holds == "old":
        return "staging" if name == "previous" else None
    return None


def _refuse_foreign(out: Path, holds: str) -> None:
    """:class:`InputError` naming the first entry of ``out`` that isasim did not write (:func:`foreign_entry`)."""
    try:
        foreign = foreign_entry(out, holds)
    except OSError as exc:
        raise InputError(f"{exc.filename or out}: cannot read ({exc.strerror or exc})") from None
    if foreign is not None:
        what = ("is not part of isasim's figures (PNG and SVG files)" if holds == "figures" else
                "is not part of an isasim output (a run's, a map's, an optimum's or reproduce's)")
        advice = ("move it out of the figures folder" if holds == "figures" else
                  "give a new or empty directory (--force replaces only such an output directory, as a whole)")
        raise InputError(f"{out}: holds {foreign}, which {what}, so nothing was changed; {advice}")


def sweep_stale(parent) -> list[Path]:
    """Remove the stale staging siblings isasim left in ``parent`` (see the module); return them.

    Stale: the name matches :data:`STAGING_NAME`, it is a directory (not a link), its PID is not
    this process, and that process is gone or the sibling is older than :data:`STALE_AGE_S`.  A
    stale ``-old-`` sibling whose ``previous`` output has no namesake in ``parent`` is first put
    back as ``NAME``, whatever it holds (a swap cut short between its two renames).  Then the
    sibling is removed only if it holds nothing, at any depth, but what isasim writes there
    (:func:`foreign_entry`, the kind ``staging``, ``old`` or ``probe``, with :data:`TMP_NAME` files).
    Errors are ignored: a sweep never stops a write."""
    parent = Path(parent)
    swept = []
    for path, match in stale_dirs(parent, STAGING_NAME):
        try:
            previous, target = path / "previous", parent / match["name"]
            if (match["kind"] == "old" and previous.is_dir() and not previous.is_symlink()
                    and not os.path.lexists(target)):
                os.replace(previous, target)        # removes nothing: whatever it holds comes back
            if foreign_entry(path, match["kind"] or "staging", tmp_files=True) is not None:
                continue
            shutil.rmtree(path)
            swept.append(path)
        except OSError:
            continue
    return swept


def stale_dirs(parent, pattern):
    """``(path, match)`` of each directory in ``parent`` (not a link) whose name ``pattern`` (a regex with a
    ``pid`` group: the process that made it) matches, and whose process is gone or which is older than
    :data:`STALE_AGE_S` (:func:`_stale`).  Errors are ignored (the entry is left out)."""
    try:
        entries = os.listdir(parent)
    except OSError:
        return
    for entry in entries:
        match = pattern.match(entry)
        if not match:
            continue
        path = Path(parent) / entry
        try:
            if path.is_symlink() or not path.is_dir() or not _stale(path, int(match["pid"])):
                continue
        except OSError:
            continue
        yield path, match


def _stale(path: Path, pid: int) -> bool:
    """Whether the sibling's process ``pid`` is gone, or the sibling is older than STALE_AGE_S."""
    if pid <= 0 or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)                     # signal 0: only asks whether the process exists
    except ProcessLookupError:
        return True
    except OSError:                         # EPERM: it exists (another user's)
        pass
    return time.time() - path.stat().st_mtime > STALE_AGE_S


@contextlib.contextmanager
def staged_directory(out_dir, force=False, names=(), holds="output", lift=()):
    """Yield an empty temporary sibling of ``out_dir``; rename it to ``out_dir`` when the block ends.

    An exception (or a Ctrl-C on the command line) inside the block removes it and leaves
    ``out_dir`` as it was.  ``force``: a previous ``out_dir`` (see :func:`check_output_dir`,
    which is called again here) is replaced at the end, checked once more for what isasim did
    not write (``holds``) right before it is moved aside.  ``lift``: names of files written
    into the staging directory that go to ``out_dir``'s parent instead, replacing their
    namesakes in the same step (``isasim plot``: ``report.html`` beside ``figures/``).
    """
    out = Path(out_dir)
    check_output_dir(out, names, force, holds)
    _mkdir(out.absolute().parent)
    holder = []

    def remove():
        for path in holder:
            shutil.rmtree(path, ignore_errors=True)

    with interrupts.on_interrupt(remove):
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.isasim-{os.getpid()}-", dir=out.absolute().parent))
        except OSError as exc:
            raise InputError(f"{out}: cannot create directory ({exc.strerror or exc})") from None
        holder.append(tmp)
        try:
            yield tmp
            _swap(tmp, out, force, holds, lift)
        finally:
            remove()


def _swap(tmp: Path, out: Path, force: bool, holds="output", lift=()) -> None:
    """Rename ``tmp`` to ``out``; an existing ``out`` is first moved aside (``force``), then removed,
    unless a file isasim did not write came into it while the block ran (:func:`foreign_entry`)."""
    old = None
    with interrupts.critical():
        try:
            if out.exists() and force and any(out.iterdir()):
                _refuse_foreign(out, holds)
                old = Path(tempfile.mkdtemp(prefix=f".{out.name}.isasim-{os.getpid()}-old-", dir=tmp.parent))
                os.replace(out, old / "previous")
            os.replace(tmp, out)                   # replaces an empty directory; refuses a full one
            for name in lift:
                os.replace(out / name, out.parent / name)
        except OSError as exc:
            if old is not None and not out.exists():
                os.replace(old / "previous", out)  # put the previous output back
            if exc.errno in (39, 17):              # ENOTEMPTY, EEXIST: appeared meanwhile
                raise InputError(f"{out}: already exists (use --force, or force=True in Python, to overwrite)") from None
            raise InputError(f"{out}: cannot write ({exc.strerror or exc})") from None
    if old is not None:
        with interrupts.on_interrupt(lambda: shutil.rmtree(old, ignore_errors=True)):
            shutil.rmtree(old, ignore_errors=True)


def _mkdir(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{folder}: cannot create directory ({exc.strerror or exc})") from None


def _write(path: Path, content) -> None:
    if callable(content):
        content(path)
    elif isinstance(content, bytes):
        path.write_bytes(content)
    elif isinstance(content, str):
        path.write_text(content, encoding="utf-8", newline="")
    else:
        path.write_text(json_text(content), encoding="utf-8", newline="")


__all__ = ["check_outputs", "check_output_dir", "staged_directory", "sweep_stale", "foreign_entry", "OUTPUT_ENTRIES",
           "STALE_AGE_S", "write_files", "json_text", "jsonable", "read_json"]
