"""Shared pieces of the property-based tests (test_fuzz_*.py): hypothesis settings, ways to
corrupt a valid input, and the one property every reader must keep.

The property: a reader given any bytes returns a valid result or raises InputError whose
message is one line and names the file. Anything else (another exception, a crash of the
C++ core, a hang) is a bug of the reader.
"""

from __future__ import annotations

import contextlib
import copy
import os
import pickle
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ess.errors import InputError
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.configuration import set_hypothesis_home_dir

# No example database (database=None below), and hypothesis' caches outside the checkout.
set_hypothesis_home_dir(Path(tempfile.gettempdir()) / "ess-hypothesis")


def fuzz_settings(max_examples: int):
    """Deterministic (the same examples every run, no database written), no deadline."""
    return settings(max_examples=max_examples, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture],
                    print_blob=False)


# Values that break readers: not numbers, not finite, too big for a float, empty, odd text.
NASTY = ["nan", "NaN", "inf", "-inf", ".inf", "1e309", "-1e309", "9" * 400, "1e-320", "0", "-0",
         "-1", "", " ", "\x00", "\t", "é", "日本", "\u2028", "\x0b", "\x1c", "true", "null", "~",
         "[1, 2]", "{a: 1}", "0x10", "1_000", "'", '"', ",", ";", "#", ":", "- x", "&a", "*a",
         "!!python/object:os.system", "%YAML 1.1", "---", "\ufeff", "\U0001f600", "../" * 5,
         "/etc/passwd", "a" * 300, "m" * 300 + ".obj", "mesh\x00.obj", "../../../etc/x.stl"]
nasty_text = st.one_of(st.sampled_from(NASTY), st.text(max_size=20),
                       st.floats().map(repr), st.integers().map(str))


@st.composite
def corrupt_bytes(draw, data: bytes) -> bytes:
    """`data` with one to three edits: byte flips, a cut at a random offset, a deleted,
    duplicated or inserted range."""
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["flip", "truncate", "delete", "insert", "duplicate"]))
        i = draw(st.integers(0, max(len(out) - 1, 0)))
        if kind == "flip" and out:
            out[i] = draw(st.integers(0, 255))
        elif kind == "truncate":
            del out[i:]
        elif kind == "delete":
            del out[i : i + draw(st.integers(1, 64))]
        elif kind == "insert":
            out[i:i] = draw(st.binary(min_size=1, max_size=32))
        else:
            out[i:i] = out[i : i + draw(st.integers(1, 64))]
    return bytes(out)


@st.composite
def corrupt_lines(draw, text: str, sep: str = ",") -> str:
    """`text` with one to three line edits: a line deleted, duplicated, swapped with another,
    replaced by random text, or one of its `sep`-separated cells replaced by a nasty value."""
    lines = text.splitlines()
    for _ in range(draw(st.integers(1, 3))):
        if not lines:
            lines = [draw(nasty_text)]
            continue
        i = draw(st.integers(0, len(lines) - 1))
        kind = draw(st.sampled_from(["delete", "duplicate", "swap", "replace", "cell", "cell"]))
        if kind == "delete":
            del lines[i]
        elif kind == "duplicate":
            lines.insert(i, lines[i])
        elif kind == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif kind == "replace":
            lines[i] = draw(nasty_text)
        else:
            cells = lines[i].split(sep)
            k = draw(st.integers(0, len(cells) - 1))
            cells[k] = draw(nasty_text)
            lines[i] = sep.join(cells)
    return "\n".join(lines) + draw(st.sampled_from(["\n", "", "\r\n"]))


def any_input(data: bytes, sep: str = ","):
    """A corrupted copy of a valid input `data`, or random bytes, or nothing at all."""
    text = data.decode("utf-8", "replace")
    return st.one_of(corrupt_bytes(data), corrupt_lines(text, sep).map(str.encode),
                     st.binary(max_size=256), st.text(max_size=200).map(str.encode),
                     st.just(b""))


# Values YAML can hold that a reader may trip on: ints too big for a float, NaN, line breaks.
NASTY_VALUES = [10**400, -(10**400), 2**64, float("nan"), float("inf"), None, True, "", [], {},
                "a\nb", "x\u2028y.obj", [1, 2, 3, 4, 5], {"a": 1}, 0, -1, -0.0, 1e-320]
yaml_values = st.one_of(st.sampled_from(NASTY_VALUES), st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=10),
              nasty_text),
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=8))


@st.composite
def corrupt_document(draw, doc, keys=("x", "zz", 1)):
    """A deep copy of the YAML document `doc` with one to three entries, at any depth,
    given another value, deleted, or renamed to one of `keys`."""
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 3))):
        node, key = doc, None
        while isinstance(node, (dict, list)) and node:  # walk down to a random entry
            key = draw(st.sampled_from(list(node) if isinstance(node, dict)
                                       else list(range(len(node)))))
            child = node[key]
            if not isinstance(child, (dict, list)) or not child or draw(st.booleans()):
                break
            node = child
        if key is None or not isinstance(node, (dict, list)):
            doc = draw(yaml_values)
            continue
        if isinstance(node, dict) and draw(st.booleans()):
            value = node.pop(key)
            if draw(st.booleans()):  # renamed, or deleted
                node[draw(st.sampled_from(list(keys)))] = value
        else:
            node[key] = draw(yaml_values)
    return doc


@contextlib.contextmanager
def time_limit(seconds: float):
    """Fails the example when the body runs longer than `seconds` (a reader that hangs)."""
    def expired(signum, frame):
        raise AssertionError(f"the reader still runs after {seconds} s: a hang")

    old = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def in_child(fn, timeout: float = 30.0):
    """fn() in a forked child process, so that a crash of the C++ core (a segfault, an abort)
    fails the one example instead of killing the test run; a hang is killed after `timeout`.
    Returns what fn returned, or re-raises (as AssertionError) what it raised."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: run, send the outcome, leave without cleanup
        os.close(read_end)
        try:
            outcome = ("ok", fn())
        except BaseException as err:  # noqa: BLE001 - everything goes back to the parent
            outcome = ("raised", err)
        try:
            payload = pickle.dumps(outcome)
        except Exception:  # noqa: BLE001 - an unpicklable result or exception
            payload = pickle.dumps(("raised", AssertionError(repr(outcome[1]))))
        with os.fdopen(write_end, "wb") as out:
            out.write(payload)
        os._exit(0)
    os.close(write_end)
    deadline = time.monotonic() + timeout
    with os.fdopen(read_end, "rb") as inp:
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            if time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                raise AssertionError(f"the reader still runs after {timeout} s: a hang")
            time.sleep(0.001)
        payload = inp.read()
    if os.WIFSIGNALED(status):
        raise AssertionError(f"the reader crashed with signal {os.WTERMSIG(status)}")
    kind, value = pickle.loads(payload)
    if kind == "raised":
        raise value
    return value


def check_input_error(err: BaseException, *names) -> None:
    """`err` is the conventions' error: an InputError of one line naming one of `names`."""
    assert isinstance(err, InputError), f"{type(err).__name__}: {err}"
    message = str(err)
    assert len(message.splitlines()) == 1, f"not one line: {message!r}"
    assert any(str(n) in message for n in names), f"names none of {names}: {message!r}"


def run_cli(*argv, cwd=None, timeout: float = 120) -> subprocess.CompletedProcess:
    """`python -m ess.cli ARGV` in a fresh interpreter (a crash of the core is its exit code)."""
    return subprocess.run([sys.executable, "-m", "ess.cli", *map(str, argv)], capture_output=True,
                          text=True, timeout=timeout, cwd=cwd)


def run_main(capsys, *argv) -> subprocess.CompletedProcess:
    """ess.cli.main(ARGV) in this process (faster; for readers without C++ code to crash),
    as a CompletedProcess of its exit status and what it printed."""
    from ess.cli import main

    capsys.readouterr()
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(argv, code, out, err)


def check_cli_error(result: subprocess.CompletedProcess, *names) -> None:
    """Exit status 2 and one line on stderr naming one of `names`, no traceback."""
    err = result.stderr
    assert result.returncode == 2, f"exit {result.returncode}: {err[-2000:]}"
    assert "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, f"not one line: {err!r}"
    assert any(str(n) in err for n in names), err
