"""files.replacing: how every output is written (atomically, through links, streams in place)."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import threading

import pytest

from robot_ipp.files import TMP_EXTRA, is_stream, replacing, write_text


def test_a_file_is_replaced_only_when_complete(tmp_path):
    out = tmp_path / "plan.json"
    out.write_text("older")
    with replacing(out) as fh:
        fh.write("newer")
        fh.flush()
        assert out.read_text() == "older"  # not yet
        assert len(list(tmp_path.iterdir())) == 2
    assert out.read_text() == "newer" and sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]


@pytest.mark.parametrize("error", [KeyboardInterrupt(), OSError(28, "No space left on device")])
def test_an_error_while_writing_keeps_the_older_file_and_leaves_no_temporary_one(tmp_path, error):
    out = tmp_path / "runs.csv"
    out.write_text("older")
    with pytest.raises(type(error)):
        with replacing(out) as fh:
            fh.write("half a")
            raise error
    assert out.read_text() == "older" and sorted(p.name for p in tmp_path.iterdir()) == ["runs.csv"]


def test_an_os_error_names_the_target_not_the_temporary_file(tmp_path):
    out = tmp_path / "p.json"
    with pytest.raises(OSError) as caught:
        with replacing(out):
            raise OSError(28, "No space left on device")  # a write's error names no file
    assert caught.value.filename == str(out) and caught.value.errno == 28


def test_an_error_about_another_file_keeps_its_name(tmp_path):
    """An input opened inside the block that fails is named as itself, not as the output."""
    with pytest.raises(FileNotFoundError) as caught:
        with replacing(tmp_path / "fixed.mcap", "wb"):
            open(tmp_path / "broken.mcap", "rb")
    assert caught.value.filename == str(tmp_path / "broken.mcap") and list(tmp_path.iterdir()) == []


def test_the_folder_of_the_file_is_made(tmp_path):
    write_text(tmp_path / "no" / "folder" / "p.json", "x")
    assert (tmp_path / "no" / "folder" / "p.json").read_text() == "x"


@pytest.mark.parametrize("how", ["absolute", "relative", "dangling"])
def test_a_link_is_written_through_and_stays_a_link(tmp_path, how):
    target = tmp_path / "real.json"
    if how != "dangling":
        target.write_text("older")
    link = tmp_path / "link.json"
    link.symlink_to("real.json" if how == "relative" else target)
    write_text(link, "newer")
    assert link.is_symlink() and target.read_text() == "newer" and len(list(tmp_path.iterdir())) == 2


def test_a_loop_of_links_is_an_error_not_replaced(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.symlink_to(b)
    b.symlink_to(a)
    with pytest.raises(OSError, match="symbolic links"):
        write_text(a, "x")
    assert a.is_symlink() and b.is_symlink()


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


def test_dev_stdout_appended_to_by_the_shell_keeps_the_earlier_lines(tmp_path):
    """`... --out /dev/stdout >> log` must not truncate log: /dev/stdout is opened without O_TRUNC."""
    log = tmp_path / "log.txt"
    log.write_text("older line\n")
    code = "from robot_ipp.files import write_text; write_text('/dev/stdout', 'newer line\\n')"
    with open(log, "a") as fh:
        subprocess.run([sys.executable, "-c", code], stdout=fh, check=True)
    assert log.read_text() == "older line\nnewer line\n"


@pytest.mark.parametrize("alias", ["/dev/stdout", "/proc/self/fd/1", "/proc/thread-self/fd/1", "/dev/fd/1"])
def test_every_alias_of_stdout_appends_under_the_shells_append(tmp_path, alias):
    log = tmp_path / "log.txt"
    log.write_text("older line\n")
    code = f"from robot_ipp.files import write_text; write_text({alias!r}, 'newer line\\n')"
    with open(log, "a") as fh:
        subprocess.run([sys.executable, "-c", code], stdout=fh, check=True)
    assert log.read_text() == "older line\nnewer line\n"


def test_dev_stdout_redirected_by_the_shell_keeps_what_the_command_prints_around_it(tmp_path):
    """`... --out /dev/stdout > log`: what is written to /dev/stdout and what the command prints
    share one offset (a copy of descriptor 1), so neither writes over the other."""
    log = tmp_path / "log.txt"
    code = ("from robot_ipp.files import write_text; print('before', flush=True); "
            "write_text('/dev/stdout', 'json\\n'); print('after')")
    with open(log, "w") as fh:
        subprocess.run([sys.executable, "-c", code], stdout=fh, check=True)
    assert log.read_text() == "before\njson\nafter\n"


def test_a_link_to_dev_stdout_is_the_stream_not_the_file_behind_it(tmp_path):
    log = tmp_path / "log.txt"
    link = tmp_path / "out.json"
    link.symlink_to("/dev/stdout")
    code = (f"from robot_ipp.files import write_text; print('before', flush=True); "
            f"write_text({str(link)!r}, 'json\\n'); write_text('//dev/stdout', 'again\\n'); print('after')")
    with open(log, "w") as fh:
        subprocess.run([sys.executable, "-c", code], stdout=fh, check=True)
    assert log.read_text() == "before\njson\nagain\nafter\n" and link.is_symlink()


def test_streams_are_devices_pipes_and_descriptor_aliases_not_files_under_dev(tmp_path):
    (tmp_path / "f").write_text("")
    assert is_stream("/dev/null") and is_stream("/proc/self/fd/1") and is_stream("/dev/stdout")
    assert not is_stream(tmp_path / "f") and not is_stream(tmp_path) and not is_stream(tmp_path / "missing")
    if os.path.isdir("/dev/shm"):
        shm = "/dev/shm/robot_ipp_test_file"
        try:
            write_text(shm, "a regular file under /dev")
            assert not is_stream(shm)  # so it is replaced atomically, and judged by its kind
        finally:
            os.unlink(shm)


def test_a_folder_or_file_of_the_temporary_name_is_left_alone(tmp_path):
    out = tmp_path / "x.json"
    taken = tmp_path / f"x.json.{os.getpid()}.tmp"
    taken.mkdir()
    write_text(out, "new")
    assert out.read_text() == "new" and taken.is_dir() and len(list(tmp_path.iterdir())) == 2


def test_a_new_file_has_the_umasks_mode_and_a_replaced_one_keeps_its_own(tmp_path):
    old = os.umask(0o022)
    try:
        write_text(tmp_path / "p.json", "{}")
        private = tmp_path / "ck.json"
        private.write_text("older")
        private.chmod(0o600)
        write_text(private, "newer")
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(tmp_path / "p.json").st_mode) == 0o644
    assert stat.S_IMODE(os.stat(private).st_mode) == 0o600 and private.read_text() == "newer"


def test_the_temporary_name_fits_in_tmp_extra(tmp_path):
    with replacing(tmp_path / "a.png", "wb"):
        (tmp,) = tmp_path.iterdir()
        assert tmp.name.startswith("a.png.") and len(tmp.name) - len("a.png") <= TMP_EXTRA


def test_the_content_is_flushed_and_synced_before_it_replaces_the_target(tmp_path, monkeypatch):
    """The temporary file is fsynced once, holding all of the content (Python's buffer flushed
    first), and only then renamed over the target: a crash after the rename finds a whole file."""
    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append(("fsync", os.fstat(fd).st_size))
        real_fsync(fd)

    def replace(src, dst):
        events.append(("replace", os.path.basename(dst)))
        real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    text = "x" * 100 + "\n"  # well within Python's buffer: on disk only once flushed
    write_text(tmp_path / "p.json", text)
    assert events == [("fsync", len(text)), ("replace", "p.json")]
    assert (tmp_path / "p.json").read_text() == text


@pytest.mark.parametrize("mode", ["a", "ab", "r+", "x", "w+"])
def test_a_mode_other_than_a_whole_write_is_refused(tmp_path, mode):
    """``replacing`` writes a whole new file: an appending or reading mode is a ValueError before
    anything is made, and the file is left as it was."""
    out = tmp_path / "log.txt"
    out.write_text("older")
    with pytest.raises(ValueError, match="mode 'w' or 'wb'"):
        with replacing(out, mode):
            pass
    assert out.read_text() == "older" and sorted(p.name for p in tmp_path.iterdir()) == ["log.txt"]


@pytest.mark.parametrize("newline, text, expect", [(None, "a\nb\n", b"a\nb\n"), ("", "a\r\nb\n", b"a\r\nb\n"),
                                                   ("\r\n", "a\nb\n", b"a\r\nb\r\n")])
def test_newline_is_that_of_open(tmp_path, newline, text, expect):
    """``newline`` is open()'s: the bytes on disk are those open(path, "w", newline=...) writes
    (a CSV writer's "\\r\\n" kept as it is with newline="")."""
    with replacing(tmp_path / "t.csv", newline=newline) as fh:
        fh.write(text)
    assert (tmp_path / "t.csv").read_bytes() == expect


def test_writing_over_a_folder_names_the_folder_and_leaves_it(tmp_path):
    """A target that is a folder: the rename fails, the error names the target (not the temporary
    file the rename was of), the folder stays and no temporary file is left."""
    folder = tmp_path / "out"
    folder.mkdir()
    with pytest.raises(OSError) as caught:
        write_text(folder, "x")
    assert caught.value.filename == str(folder) and caught.value.filename2 is None
    assert folder.is_dir() and sorted(p.name for p in tmp_path.iterdir()) == ["out"]
