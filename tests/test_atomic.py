"""files/atomic.py: a file appears complete or not at all, and no temporary file is left."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from excavsim.files.atomic import (
    TEMPORARY_GLOB,
    temporary_name,
    write_all_atomic,
    write_atomic,
    write_text_atomic,
)


def _names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_the_file_appears_complete(tmp_path):
    seen = []

    def write(tmp: Path) -> None:
        assert tmp.parent == tmp_path and tmp.name != "out.txt"
        tmp.write_text("first half, ")
        seen.append((tmp_path / "out.txt").exists())  # not there while being written
        with tmp.open("a") as f:
            f.write("second half")

    assert write_atomic(tmp_path / "out.txt", write) == tmp_path / "out.txt"
    assert seen == [False]
    assert (tmp_path / "out.txt").read_text() == "first half, second half"
    assert _names(tmp_path) == ["out.txt"]


def test_write_text_atomic_replaces_and_accepts_a_text_path(tmp_path):
    target = tmp_path / "a.json"
    target.write_text("old")
    assert write_text_atomic(str(target), "néw\n") == target
    assert target.read_bytes() == "néw\n".encode()
    assert write_text_atomic(target, "x", fsync=False) == target and target.read_text() == "x"
    assert _names(tmp_path) == ["a.json"]


@pytest.mark.parametrize("error", [OSError("disk full"), KeyboardInterrupt()])
def test_a_failing_writer_leaves_neither_target_nor_temporary_file(tmp_path, error):
    def write(tmp: Path) -> None:
        tmp.write_bytes(b"half")
        raise error

    with pytest.raises(type(error)):
        write_atomic(tmp_path / "out.bin", write)
    assert _names(tmp_path) == []


def test_an_existing_target_is_untouched_when_the_writer_fails(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("the old content")

    def write(tmp: Path) -> None:
        tmp.write_text("the new con")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        write_atomic(target, write)
    assert target.read_text() == "the old content"
    assert _names(tmp_path) == ["out.txt"]


def test_a_writer_that_writes_nothing_fails_and_keeps_the_target(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("kept")
    with pytest.raises(FileNotFoundError):
        write_atomic(target, lambda tmp: None)
    assert target.read_text() == "kept" and _names(tmp_path) == ["out.txt"]


def test_write_all_renames_nothing_until_every_writer_finished(tmp_path):
    (tmp_path / "a.txt").write_text("old a")

    def boom(tmp: Path) -> None:
        tmp.write_text("half")
        raise OSError("disk full")

    writers = {tmp_path / "a.txt": lambda p: p.write_text("new a"), tmp_path / "b.txt": boom}
    with pytest.raises(OSError, match="disk full"):
        write_all_atomic(writers)
    assert _names(tmp_path) == ["a.txt"] and (tmp_path / "a.txt").read_text() == "old a"
    paths = write_all_atomic(
        {
            tmp_path / "b.txt": lambda p: p.write_text("b"),
            tmp_path / "a.txt": lambda p: p.write_text("a"),
        }
    )
    assert paths == [tmp_path / "b.txt", tmp_path / "a.txt"]
    assert (tmp_path / "a.txt").read_text() == "a" and (tmp_path / "b.txt").read_text() == "b"
    assert _names(tmp_path) == ["a.txt", "b.txt"]


def test_one_target_given_twice_is_refused(tmp_path):
    with pytest.raises(ValueError, match="given twice"):
        write_all_atomic({tmp_path / "a": Path.touch, str(tmp_path / "a"): Path.touch})
    assert _names(tmp_path) == []


def test_temporary_names_are_hidden_unique_and_match_the_glob(tmp_path):
    target = tmp_path / "results.parquet"
    names = {temporary_name(target) for _ in range(1000)}
    assert len(names) == 1000
    for name in names:
        assert name.parent == tmp_path and name.name.startswith(".results.parquet.")
        assert name.match(TEMPORARY_GLOB)


def test_concurrent_writers_do_not_corrupt(tmp_path):
    """Threads writing the same target: it always holds one writer's whole content."""
    target = tmp_path / "shared.txt"
    contents = [f"{i:02d}:" + str(i) * 200_000 for i in range(8)]
    errors: list[BaseException] = []
    barrier = threading.Barrier(len(contents))

    def writer(text: str) -> None:
        try:
            barrier.wait()
            for _ in range(5):

                def write(tmp: Path) -> None:
                    with tmp.open("w") as f:  # in pieces, so the writes interleave
                        for k in range(0, len(text), 10_000):
                            f.write(text[k : k + 10_000])

                write_atomic(target, write)
                assert target.read_text() in contents  # readers never see a mix
        except BaseException as exc:  # noqa: BLE001 - reported by the main thread
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(c,)) for c in contents]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert target.read_text() in contents
    assert _names(tmp_path) == ["shared.txt"]


@pytest.mark.skipif(os.name != "posix", reason="pids are checked on POSIX")
def test_the_next_write_removes_what_a_killed_writer_left(tmp_path):
    """A writer killed mid-write (SIGKILL) leaves its temporary file; the next write of the same
    target removes it when its pid no longer runs, and keeps a live writer's."""
    import subprocess
    import sys

    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    )
    dead_pid = int(dead.stdout)
    target = tmp_path / "signals.csv"
    stale = tmp_path / f".signals.csv.{dead_pid}-abcdef.tmp"
    live = tmp_path / ".signals.csv.1-abcdef.tmp"  # pid 1 always runs
    other = tmp_path / f".metrics.json.{dead_pid}-abcdef.tmp"  # another target's: not this write's
    for p in (stale, live, other):
        p.write_text("half")
    write_text_atomic(target, "done")
    assert target.read_text() == "done"
    assert not stale.exists() and live.exists() and other.exists()
