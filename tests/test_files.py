"""files.replacing: how every output is written (atomically, through links, streams in place)."""

from __future__ import annotations

import os
import stat
import threading

import pytest

from robot_ipp.files import TMP_EXTRA, is_stream, replacing, write_text


def test_a_file_is_replaced_only_when_complete(tmp_path):
    out = tmp_path / "plan.json"
    out.write_text("older")
    with replacing(out) as tmp:
        assert tmp.parent == tmp_path and tmp != out and tmp.exists()
        tmp.write_text("newer")
        assert out.read_text() == "older"  # not yet
    assert out.read_text() == "newer" and sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]


@pytest.mark.parametrize("error", [KeyboardInterrupt(), OSError(28, "No space left on device")])
def test_an_error_while_writing_keeps_the_older_file_and_leaves_no_temporary_one(tmp_path, error):
    out = tmp_path / "runs.csv"
    out.write_text("older")
    with pytest.raises(type(error)):
        with replacing(out) as tmp:
            tmp.write_text("half a")
            raise error
    assert out.read_text() == "older" and sorted(p.name for p in tmp_path.iterdir()) == ["runs.csv"]


def test_a_link_is_written_through_and_stays_a_link(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("older")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    write_text(link, "newer")
    assert link.is_symlink() and os.readlink(link) == str(target) and target.read_text() == "newer"


def test_a_pipe_is_written_in_place_not_replaced_by_a_file(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()), daemon=True)
    reader.start()
    assert is_stream(fifo)
    write_text(fifo, "through the pipe")
    reader.join(timeout=10)
    assert got == ["through the pipe"] and stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_streams_are_devices_pipes_and_paths_under_dev_or_proc(tmp_path):
    (tmp_path / "f").write_text("")
    assert is_stream("/dev/null") and is_stream("/proc/self/fd/1")
    assert not is_stream(tmp_path / "f") and not is_stream(tmp_path) and not is_stream(tmp_path / "missing")


def test_a_folder_or_file_of_the_temporary_name_is_left_alone(tmp_path):
    out = tmp_path / "x.json"
    taken = tmp_path / f"x.json.{os.getpid()}.tmp"
    taken.mkdir()
    write_text(out, "new")
    assert out.read_text() == "new" and taken.is_dir() and len(list(tmp_path.iterdir())) == 2


def test_the_new_file_has_the_umasks_mode_not_a_private_one(tmp_path):
    old = os.umask(0o022)
    try:
        write_text(tmp_path / "p.json", "{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(tmp_path / "p.json").st_mode) == 0o644


def test_the_temporary_name_fits_in_tmp_extra(tmp_path):
    with replacing(tmp_path / "a.png", suffix=".png") as tmp:
        assert len(tmp.name) - len("a.png") <= TMP_EXTRA and tmp.name.endswith(".png")
