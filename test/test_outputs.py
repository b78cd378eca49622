"""Outputs behave like the usual tools, and bad output paths are refused before the work.

Devices, FIFOs and symlinks are written through; a full disk leaves no partial file.
Read-only and full file systems are real tmpfs mounts (the tests run as root, and root writes
into a chmod 0555 folder); without the right to mount those cases are skipped, and ENOSPC is
still tested with a full device. Device nodes are private copies made with mknod in the
test's folder: the shared /dev is never written.
"""

import contextlib
import json
import os
import socket
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from srb_jump_planner.export import IMAGE_FORMATS, MIN_FREE_BYTES, OutputError, OutputSet

ROOT = Path(__file__).resolve().parents[1]
SRB_JUMP = str(Path(sys.executable).with_name("srb-jump"))
GOLDEN = ROOT / "test" / "golden" / "default_vertical_plan.json"


def srb_jump(*args, timeout=300):
    return subprocess.run([SRB_JUMP, *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT, timeout=timeout)


@pytest.fixture
def srb_jump_here(capfd, monkeypatch):
    """`srb-jump args...` as its main() in this process (output from the file descriptors).

    For the refusals, which are about the checks, not the process: each command also runs
    as a process of its own in a test of this file.
    """
    from srb_jump_apps import cli

    monkeypatch.chdir(ROOT)

    def run(*args):
        capfd.readouterr()
        code = cli.main([str(a) for a in args])
        out, err = capfd.readouterr()
        return subprocess.CompletedProcess(["srb-jump", *map(str, args)], code, out, err)
    return run


def one_line_error(out, *words):
    """Exit 2 with one line on stderr holding `words`, nothing on stdout, no traceback."""
    assert out.returncode == 2, (out.returncode, out.stdout[-500:], out.stderr[-2000:])
    assert out.stdout == "" and "Traceback" not in out.stderr
    assert out.stderr.count("\n") == 1, out.stderr
    for word in words:
        assert word in out.stderr, out.stderr


def writer_of(text, calls=None):
    def write(path):
        if calls is not None:
            calls.append(path)
        Path(path).write_text(text)
    return write


@pytest.fixture
def null_device(tmp_path):
    """A private copy of /dev/null (a character device node) in the test's folder."""
    path = tmp_path / "null"
    try:
        os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    except PermissionError:
        pytest.skip("mknod needs root")
    return path


def is_null_device(path):
    st = os.lstat(path)
    return stat.S_ISCHR(st.st_mode) and st.st_rdev == os.makedev(1, 3)


@contextlib.contextmanager
def tmpfs(path, options):
    path.mkdir(exist_ok=True)
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({proc.stderr.strip()[:100]})")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


@pytest.fixture
def readonly_dir(tmp_path):
    """A folder nobody can create files in: a read-only mount for root, chmod 0555 otherwise."""
    if os.geteuid() != 0:
        path = tmp_path / "ro"
        path.mkdir()
        path.chmod(0o555)
        yield path
        path.chmod(0o755)
        return
    with tmpfs(tmp_path / "ro", "ro,size=1m") as path:
        yield path


@pytest.fixture
def full_dir(tmp_path):
    """A file system with no space left (a 64 KiB tmpfs, filled)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root; a full device covers ENOSPC")
    with tmpfs(tmp_path / "full", "size=64k") as path:
        with contextlib.suppress(OSError), open(path / "filler", "wb") as fh:
            for _ in range(1000):
                fh.write(b"x" * 4096)
                fh.flush()
        yield path


@pytest.fixture
def small_dir(tmp_path):
    """A 128 KiB tmpfs: passes the free-space check, fills while outputs are written."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root; a full device covers ENOSPC")
    with tmpfs(tmp_path / "small", "size=128k") as path:
        yield path


# ------------------------------------------------------------------ OutputSet, unit level
def test_a_device_is_written_through_and_stays_a_device(null_device, tmp_path):
    calls = []
    outputs = OutputSet()
    outputs.add("--out", null_device, writer_of("plan", calls))
    outputs.add("--csv", tmp_path / "p.csv", writer_of("csv"))
    assert outputs.commit() == [str(null_device), str(tmp_path / "p.csv")]
    assert is_null_device(null_device) and calls and calls[0] != str(null_device)
    assert (tmp_path / "p.csv").read_text() == "csv"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["null", "p.csv"]


def test_a_fifo_gets_the_content_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    outputs = OutputSet()
    outputs.add("--json", fifo, writer_of('{"a": 1}\n'))
    outputs.commit()
    reader.join(10)
    assert got == [b'{"a": 1}\n'] and stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_an_open_descriptor_is_written_where_it_stands():
    read_end, write_end = os.pipe()
    try:
        outputs = OutputSet()
        outputs.add("--out", f"/dev/fd/{write_end}", writer_of("through the descriptor"))
        outputs.commit()
        os.close(write_end)
        write_end = None
        assert os.read(read_end, 1000) == b"through the descriptor"
    finally:
        os.close(read_end)
        if write_end is not None:
            os.close(write_end)


def test_a_symlink_stays_and_its_target_gets_the_content(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    target = elsewhere / "real.json"
    target.write_text("old")
    target.chmod(0o640)
    link = tmp_path / "link.json"
    link.symlink_to(target)
    dangling = tmp_path / "new.csv"
    dangling.symlink_to(elsewhere / "created.csv")
    outputs = OutputSet()
    outputs.add("--out", link, writer_of("new"))
    outputs.add("--csv", dangling, writer_of("made"))
    outputs.commit()
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text() == "new" and target.stat().st_mode & 0o777 == 0o640
    assert dangling.is_symlink() and (elsewhere / "created.csv").read_text() == "made"
    assert sorted(p.name for p in elsewhere.iterdir()) == ["created.csv", "real.json"]


def test_two_names_of_one_file_are_one_output(tmp_path):
    (tmp_path / "a.json").write_text("")
    (tmp_path / "b.json").symlink_to(tmp_path / "a.json")
    outputs = OutputSet()
    outputs.add("--out", tmp_path / "a.json", writer_of("a"))
    with pytest.raises(OutputError, match="the same path is given for another output"):
        outputs.add("--csv", tmp_path / "b.json", writer_of("b"))


def test_the_outputs_folder_is_made_when_missing_and_no_other(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    outputs, calls = OutputSet(), []
    outputs.add("--out", "out/plans/plan.json", writer_of("p", calls))
    outputs.commit()
    assert (tmp_path / "out" / "plans" / "plan.json").read_text() == "p"
    with pytest.raises(OutputError, match=f"folder {tmp_path}/outs does not exist"):
        OutputSet().add("--out", "outs/plan.json", writer_of("x", calls))
    assert not (tmp_path / "outs").exists()


def test_bad_paths_are_refused_when_added(tmp_path, readonly_dir):
    (tmp_path / "file").write_text("")
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(tmp_path / "sock"))
    cases = [
        (tmp_path, "it is a folder"),
        (f"{tmp_path}/", "the path ends in '/'"),
        (f"{tmp_path}/newdir/", "the path ends in '/'"),
        (tmp_path / "missing" / "x.json", f"folder {tmp_path}/missing does not exist"),
        (tmp_path / "file" / "x.json", f"{tmp_path}/file is not a folder"),
        (tmp_path / "sock", "it is a socket"),
        (readonly_dir / "x.json", f"folder {readonly_dir} is not writable"),
        ("/dev/fd/999", "file descriptor 999 is not open"),
    ]
    if os.geteuid() == 0:
        os.mknod(tmp_path / "blk", 0o600 | stat.S_IFBLK, os.makedev(7, 250))
        cases.append((tmp_path / "blk", "it is a block device"))
    calls = []
    for path, words in cases:
        with pytest.raises(OutputError) as err:
            OutputSet().add("--out", path, writer_of("x", calls))
        message = str(err.value)
        assert message.startswith(f"--out: cannot write {path}: ") and words in message, message
        assert message.endswith("; nothing was written") and "\n" not in message
    assert calls == []
    sock.close()


@pytest.mark.parametrize("name, ok", [("a.png", True), ("a.SVG", True), ("a.pdf", True),
                                      ("a.jpg", True), ("noext", False), ("a.gif", False),
                                      ("a.png.txt", False)])
def test_a_plot_needs_an_image_extension(tmp_path, name, ok):
    outputs = OutputSet()
    if ok:
        outputs.add("--plot", tmp_path / name, writer_of("img"))
        return
    with pytest.raises(OutputError) as err:
        outputs.add("--plot", tmp_path / name, writer_of("img"))
    assert ", ".join(IMAGE_FORMATS) in str(err.value)


def test_a_plot_to_a_device_is_png(null_device):
    calls = []
    outputs = OutputSet()
    outputs.add("--plot", null_device, writer_of("img", calls))
    outputs.commit()
    assert calls[0].endswith(".png") and is_null_device(null_device)


def test_a_full_file_system_is_refused_before_the_work(full_dir):
    with pytest.raises(OutputError, match=rf"folder {full_dir} has \d+ KiB free, below the "
                       f"{MIN_FREE_BYTES // 1024} KiB an output needs; nothing was written"):
        OutputSet().add("--out", full_dir / "plan.json", writer_of("x"))


def test_a_disk_that_fills_while_writing_leaves_no_partial_file(small_dir):
    keep = small_dir / "keep.json"
    keep.write_text("kept")
    outputs = OutputSet()
    outputs.add("--out", keep, writer_of("x" * 100_000))
    outputs.add("--plot", small_dir / "p.png", writer_of("y" * 100_000))
    with pytest.raises(OutputError, match="No space left on device; nothing was written"):
        outputs.commit()
    assert keep.read_text() == "kept" and sorted(os.listdir(small_dir)) == ["keep.json"]


def test_a_full_device_fails_cleanly_and_first(tmp_path):
    # A private copy of /dev/full, so that nothing here can touch the shared one.
    full = tmp_path / "full"
    try:
        os.mknod(full, 0o666 | stat.S_IFCHR, os.makedev(1, 7))
    except PermissionError:
        if not stat.S_ISCHR(os.stat("/dev/full").st_mode):
            pytest.skip("no full device to write to")
        full = Path("/dev/full")
    keep = tmp_path / "keep.json"
    keep.write_text("kept")
    outputs = OutputSet()
    outputs.add("--csv", keep, writer_of("new"))
    outputs.add("--out", full, writer_of("x" * 10_000))
    with pytest.raises(OutputError, match=f"--out: cannot write {full}: No space left on "
                       "device; nothing was written"):
        outputs.commit()
    assert keep.read_text() == "kept" and stat.S_ISCHR(os.lstat(full).st_mode)
    assert sorted(os.listdir(tmp_path)) == sorted(["keep.json"] + (
        ["full"] if full.parent == tmp_path else []))


# ------------------------------------------------------------------ srb-jump plan
def test_plan_writes_through_a_device_and_a_symlink(tmp_path, null_device):
    real = tmp_path / "real.csv"
    real.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    out = srb_jump("plan", "--height", "0.1", "--quiet", "--out", null_device, "--csv", link,
                   "--export-c", null_device, "--plot", null_device)
    assert out.returncode == 0, out.stderr
    assert is_null_device(null_device) and link.is_symlink()
    assert real.read_text().startswith("knot,t,phase,")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.csv", "null", "real.csv"]


def test_plan_to_dev_stdout_is_the_plan():
    out = srb_jump("plan", "--height", "0.1", "--quiet", "--out", "/dev/stdout")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["format"] == "srb_jump_plan/2"


BAD_PLAN_OUTPUTS = {
    "folder": (("--out", "{tmp}"), "--out: cannot write {tmp}: it is a folder"),
    "trailing_slash": (("--export-c", "{tmp}/newdir/"), "--export-c: cannot write "
                       "{tmp}/newdir/: the path ends in '/'"),
    "no_image_extension": (("--plot", "{tmp}/noext"), "--plot: cannot write {tmp}/noext: the "
                           "name has no extension; end it in one of .png, .svg, .pdf, .jpg"),
    "read_only": (("--out", "{ro}/p.json"), "--out: cannot write {ro}/p.json: folder {ro} is "
                  "not writable"),
    "full": (("--csv", "{full}/p.csv"), "--csv: cannot write {full}/p.csv: folder {full} has "
             "0 KiB free"),
}


@pytest.mark.parametrize("case", list(BAD_PLAN_OUTPUTS))
def test_plan_refuses_a_bad_output_before_loading_anything(tmp_path, request, case,
                                                          srb_jump_here):
    args, words = BAD_PLAN_OUTPUTS[case]
    places = {"tmp": str(tmp_path)}
    if "{ro}" in words:
        places["ro"] = str(request.getfixturevalue("readonly_dir"))
    if "{full}" in words:
        places["full"] = str(request.getfixturevalue("full_dir"))
    args = [a.format(**places) for a in args]
    before = sorted(os.listdir(tmp_path))
    t0 = time.perf_counter()
    # An unknown robot too: the output error comes first, so it was checked before any work.
    out = srb_jump_here("plan", "--robot", "nope", "--out", tmp_path / "keep.json", *args)
    one_line_error(out, words.format(**places), "nothing was written")
    assert time.perf_counter() - t0 < 30
    assert sorted(os.listdir(tmp_path)) == before


def test_plan_outputs_that_fill_the_disk_leave_nothing(small_dir):
    out = srb_jump("plan", "--height", "0.1", "--out", small_dir / "p.json", "--csv",
                   small_dir / "p.csv", "--export-c", small_dir / "p.h", "--plot",
                   small_dir / "p.png")
    one_line_error(out, "No space left on device; nothing was written")
    assert os.listdir(small_dir) == []


# ------------------------------------------------------------------ srb-jump sim
def test_sim_writes_through_a_symlink_and_a_device(tmp_path, null_device):
    real = tmp_path / "result.json"
    link = tmp_path / "link.json"
    link.symlink_to(real)
    out = srb_jump("sim", "--plan", GOLDEN, "--stand-time", "0.2", "--settle-time", "0.3",
                   "--out", link, "--plot", null_device)
    assert out.returncode == 0, out.stderr
    assert link.is_symlink() and json.loads(real.read_text())["format"] == "srb_jump_result/1"
    assert is_null_device(null_device)


@pytest.mark.parametrize("args, words", [
    (("--out", "{tmp}"), "--out: cannot write {tmp}: it is a folder"),
    (("--plot", "{tmp}/noext"), "--plot: cannot write {tmp}/noext: the name has no extension"),
    (("--video", "{tmp}/v/"), "--video: cannot write {tmp}/v/: the path ends in '/'"),
    (("--out", "{tmp}/missing/r.json"), "folder {tmp}/missing does not exist"),
])
def test_sim_refuses_a_bad_output_before_reading_the_plan(tmp_path, args, words, srb_jump_here):
    out = srb_jump_here("sim", "--plan", tmp_path / "no_such_plan.json",
                   *[a.format(tmp=tmp_path) for a in args])
    one_line_error(out, words.format(tmp=tmp_path))


def test_sim_refuses_a_read_only_folder(readonly_dir, tmp_path, srb_jump_here):
    out = srb_jump_here("sim", "--plan", tmp_path / "no_such_plan.json", "--out",
                   readonly_dir / "r.json")
    one_line_error(out, f"folder {readonly_dir} is not writable")


# ------------------------------------------------------------------ srb-jump library
def test_library_through_a_symlink_keeps_the_link(tmp_path):
    folder = tmp_path / "real_library"
    folder.mkdir()
    link = tmp_path / "lib"
    link.symlink_to(folder)
    out = srb_jump("library", "--height", "0.1", "--quiet", "--out", link)
    assert out.returncode == 0, out.stderr
    assert link.is_symlink() and json.loads((folder / "index.json").read_text())["format"] \
        == "srb_jump_library/1"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lib", "real_library"]


@pytest.mark.parametrize("where, words", [
    ("device", "--out: {path} is not a folder"),
    ("read_only", "--out: cannot write {path}: folder {parent} is not writable"),
    ("full", "--out: cannot write {path}: folder {parent} has 0 KiB free"),
    ("missing", "--out: cannot write {path}: folder {parent} does not exist"),
])
def test_library_refuses_a_bad_folder_before_loading_anything(tmp_path, request, where, words,
                                                              srb_jump_here):
    if where == "device":
        path = request.getfixturevalue("null_device")
    elif where == "read_only":
        path = request.getfixturevalue("readonly_dir") / "lib"
    elif where == "full":
        path = request.getfixturevalue("full_dir") / "lib"
    else:
        path = tmp_path / "missing" / "lib"
    out = srb_jump_here("library", "--robot", "nope", "--out", path)
    one_line_error(out, words.format(path=path, parent=path.parent))


# ------------------------------------------------------------------ srb-jump sweep
@pytest.mark.parametrize("where, words", [
    ("device", "--out: {path} is not a folder"),
    ("read_only", "--out: cannot write {path}: folder {parent} is not writable"),
    ("full", "--out: cannot write {path}: folder {parent} has 0 KiB free"),
])
def test_sweep_refuses_a_bad_folder_before_loading_anything(request, where, words,
                                                            srb_jump_here):
    if where == "device":
        path = request.getfixturevalue("null_device")
    elif where == "read_only":
        path = request.getfixturevalue("readonly_dir") / "sweep"
    else:
        path = request.getfixturevalue("full_dir") / "sweep"
    # The device case as the command runs it, the others in this process.
    run = srb_jump if where == "device" else srb_jump_here
    out = run("sweep", "--robot", "nope", "--out", path)
    one_line_error(out, words.format(path=path, parent=path.parent))


# ------------------------------------------------------------------ srb-jump analyze
def test_analyze_writes_through_and_refuses_a_bad_plot_name(tmp_path, null_device, capsys):
    pytest.importorskip("rosbags")
    from test_bag import write_scenario

    from srb_jump_apps import cli

    bag = write_scenario(tmp_path / "bag")
    real = tmp_path / "report.json"
    link = tmp_path / "link.json"
    link.symlink_to(real)
    assert cli.main(["analyze", str(bag), "--json", str(link), "--plot", str(null_device)]) == 0
    assert link.is_symlink() and "planned" in json.loads(real.read_text())
    assert is_null_device(null_device)
    capsys.readouterr()
    assert cli.main(["analyze", str(bag), "--plot", str(tmp_path / "noext")]) == 2
    err = capsys.readouterr().err
    assert "--plot: cannot write" in err and "the name has no extension" in err


# ------------------------------------------------------------------ srb-jump call
def test_call_refuses_a_folder_before_calling(tmp_path, ros_env):
    out = subprocess.run([sys.executable, "-m", "srb_jump_apps.cli", "call", "--out",
                          f"{tmp_path}/", "--timeout", "60"], capture_output=True, text=True,
                         cwd=ROOT, timeout=60, env=ros_env)
    one_line_error(out, f"--out: cannot write {tmp_path}/: the path ends in '/'")
