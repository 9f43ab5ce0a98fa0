"""Mission checkpoints: the whole state of a mission after every scan, so that a mission
killed at any moment (SIGKILL, power loss) goes on from its last scan with `--resume`.

One file, `checkpoint.pkl` in the mission folder, replaced in one rename after it was
written and synced: a kill while it is written leaves the previous checkpoint whole. It
holds two pickles: a small header (what kind of mission, which world, which scan), then the
mission object itself. Objects that must not be copied into it are stored by reference
(`persistent_id`) and opened again on load:
- what the resumed run brings itself: the ground truth of a simulation (a world folder,
  read-only, hundreds of MB), or the robot's ROS interfaces and its journal;
- the journal and the growing point-cloud files: their name in the mission folder and their
  length at the checkpoint. On resume each file is cut back to that length, so the events
  and points written after the checkpoint are written again, the same, by the resumed run.
The C++ maps pickle themselves (OccupancyMap.toBytes: every node's log-odds), and the
random generator pickles its state: the resumed mission goes on exactly as the original.

The mission is pickled when save() is called, so the checkpoint is its state at that moment;
compressing the pickle (zlib level 1: a hall's LiDAR model is ~20 times smaller) and writing
the file run in a background thread, since both release the GIL and take a second or two on
a hall, while the mission goes on. The next save(), load(), remove() and wait() of the same
folder first wait for it (and raise what it raised). A kill while it writes leaves the
previous checkpoint, whose recorded file lengths the resumed run cuts back to.
"""

from __future__ import annotations

import io
import os
import pickle
import threading
import zlib
from pathlib import Path

from ess.errors import InputError
from ess.journal import Journal
from ess.sim.clouds import CloudWriter

CHECKPOINT = "checkpoint.pkl"
FORMAT = 3  # 3: a LAZ cloud grows as LAZ, its state is head and tail bytes; 2: the mission
#   pickle zlib-compressed as a whole
# Types whose objects are never a shared object, a journal or a cloud file: pickled as they are.
_PLAIN = frozenset({float, int, bool, str, bytes, tuple, list, dict, type(None)})
_writers: dict[str, threading.Thread] = {}  # folder -> the thread writing its checkpoint
_failures: dict[str, BaseException] = {}  # folder -> what its last writer raised


class _Pickler(pickle.Pickler):
    def __init__(self, file, folder: Path, shared: dict):
        super().__init__(file, protocol=pickle.HIGHEST_PROTOCOL)
        self.folder, self.shared = folder, {id(v): k for k, v in shared.items()}

    def persistent_id(self, obj):
        if type(obj) in _PLAIN:  # most of the ~50k objects of a mission: no lookups for them
            return None
        name = self.shared.get(id(obj))
        if name is not None:
            return ("shared", name)
        if isinstance(obj, Journal):
            return ("journal", _name(obj.path, self.folder), obj.sync())
        if isinstance(obj, CloudWriter):
            return ("cloud", _name(obj.path, self.folder), *obj.sync())
        return None


class _Unpickler(pickle.Unpickler):
    def __init__(self, file, folder: Path, shared: dict):
        super().__init__(file)
        self.folder, self.shared = folder, shared
        self.opened: dict[tuple, object] = {}  # one object per file, however often named

    def persistent_load(self, pid):
        kind, name, *state = pid
        if kind == "shared":
            return self.shared[name]
        if pid not in self.opened:
            reopen = Journal.reopen if kind == "journal" else CloudWriter.reopen
            self.opened[pid] = reopen(self.folder / name, *state)
        return self.opened[pid]


def _name(path: Path, folder: Path) -> str:
    """A file's name inside the mission folder (the folder may be moved before a resume)."""
    return str(Path(path).resolve().relative_to(folder.resolve()))


def save(folder: Path, header: dict, mission, shared: dict) -> None:
    """Checkpoints `mission` as it is now; `shared` maps names to objects pickled by
    reference (given to load() again). The file is written in the background (module doc)."""
    folder = Path(folder)
    wait(folder)
    body = io.BytesIO()
    _Pickler(body, folder, shared).dump(mission)
    head = pickle.dumps({"format": FORMAT, **header}, protocol=pickle.HIGHEST_PROTOCOL)
    writer = threading.Thread(target=_write, args=(folder, head, body), name="checkpoint")
    _writers[_key(folder)] = writer
    writer.start()


def wait(folder: Path) -> None:
    """Waits until the folder's checkpoint is on disk; raises what its writer raised."""
    key = _key(folder)
    writer = _writers.pop(key, None)
    if writer is not None:
        writer.join()
    failure = _failures.pop(key, None)
    if failure is not None:
        raise failure


def _key(folder: Path) -> str:
    return str(Path(folder).resolve())


def _write(folder: Path, head: bytes, body: io.BytesIO) -> None:
    path, tmp = folder / CHECKPOINT, folder / f".{CHECKPOINT}.partial"
    try:
        data = zlib.compress(body.getbuffer(), 1)
        with open(tmp, "wb") as f:
            f.write(head)
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _sync_folder(folder)
    except BaseException as err:  # noqa: BLE001 - handed to the mission's thread by wait()
        _failures[_key(folder)] = err


def read_header(folder: Path) -> dict:
    """The header of the folder's checkpoint; InputError when there is none to resume."""
    path = Path(folder) / CHECKPOINT
    if not path.is_file():
        raise InputError("no checkpoint to resume from (a mission writes checkpoint.pkl "
                         "after its first scan; a finished mission has none)", path=folder)
    with open(path, "rb") as f:
        try:
            header = pickle.load(f)
        except (pickle.UnpicklingError, EOFError, ValueError) as err:
            raise InputError(f"unreadable checkpoint ({err})", path=path) from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise InputError("checkpoint of another ESS version (format "
                         f"{header.get('format') if isinstance(header, dict) else '?'}, "
                         f"expected {FORMAT})", path=path)
    return header


def load(folder: Path, shared: dict):
    """The mission object of the checkpoint, its files cut back to the checkpoint."""
    wait(folder)
    path = Path(folder) / CHECKPOINT
    with open(path, "rb") as f:
        pickle.load(f)  # the header
        try:
            body = io.BytesIO(zlib.decompress(f.read()))
            return _Unpickler(body, Path(folder), shared).load()
        except InputError:  # a file of the mission is not as the checkpoint left it
            raise
        except Exception as err:  # noqa: BLE001 - any damage: the checkpoint is unreadable
            raise InputError(f"unreadable checkpoint ({type(err).__name__}: {err})",
                             path=path) from None


def remove(folder: Path) -> None:
    """A mission that ended has nothing to resume."""
    wait(folder)
    (Path(folder) / CHECKPOINT).unlink(missing_ok=True)


def _sync_folder(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)  # the rename itself is durable
    finally:
        os.close(fd)
