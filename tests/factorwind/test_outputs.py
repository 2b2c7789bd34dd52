"""OutputSet: outputs checked before the work, renamed together after it, earlier files never lost."""

from __future__ import annotations

import errno
import os
import subprocess

import pytest

from factorwind import outputs
from factorwind.errors import OutputError
from factorwind.outputs import OutputSet


def _files(folder):
    return sorted(p.name for p in folder.iterdir())


def test_all_outputs_appear_together_and_no_temporary_is_left(tmp_path):
    with OutputSet() as outs:
        a = outs.add(tmp_path / "a.mcap", "-o")
        b = outs.add(tmp_path / "b.csv", "--csv")
        assert a.suffix == ".mcap" and a.parent == tmp_path  # the writer sees the target's suffix
        a.write_text("A")
        b.write_text("B")
        assert not (tmp_path / "a.mcap").exists()  # nothing under a user's name before the end
    assert (tmp_path / "a.mcap").read_text() == "A" and (tmp_path / "b.csv").read_text() == "B"
    assert _files(tmp_path) == ["a.mcap", "b.csv"]


def test_a_failure_leaves_earlier_files_as_they_were(tmp_path):
    (tmp_path / "a.mcap").write_text("earlier A")
    with pytest.raises(RuntimeError), OutputSet() as outs:
        outs.add(tmp_path / "a.mcap", "-o").write_text("new A")
        outs.add(tmp_path / "b.csv", "--csv").write_text("new B")
        raise RuntimeError("the estimator failed")
    assert (tmp_path / "a.mcap").read_text() == "earlier A"
    assert _files(tmp_path) == ["a.mcap"]


def test_a_missing_folder_is_one_line_before_any_work(tmp_path):
    (tmp_path / "a.mcap").write_text("earlier")
    with pytest.raises(OutputError, match=r"out/b.csv: cannot write \(--csv\): folder .*out does not exist"):
        with OutputSet() as outs:
            outs.add(tmp_path / "a.mcap", "-o")
            outs.add(tmp_path / "out" / "b.csv", "--csv")
    assert _files(tmp_path) == ["a.mcap"] and (tmp_path / "a.mcap").read_text() == "earlier"


def test_a_file_where_a_folder_should_be(tmp_path):
    (tmp_path / "plain").write_text("x")
    with pytest.raises(OutputError, match=r"plain/sub/x.png: cannot write \(--plot\): .*plain is a file, not a folder"):
        OutputSet().add(tmp_path / "plain" / "sub" / "x.png", "--plot")


def test_a_folder_as_target(tmp_path):
    (tmp_path / "d").mkdir()
    with pytest.raises(OutputError, match=r"d: cannot write \(-o\): it is a folder"):
        OutputSet().add(tmp_path / "d", "-o")


def test_the_same_file_twice(tmp_path):
    outs = OutputSet()
    outs.add(tmp_path / "x.mcap", "-o")
    with pytest.raises(OutputError, match=r"-o writes the same file"):
        outs.add(tmp_path / "." / "x.mcap", "--csv")
    outs.discard()
    assert _files(tmp_path) == []


@pytest.mark.parametrize(("code", "words"), [(errno.EROFS, "read-only file system"),
                                             (errno.EACCES, "permission denied")])
def test_an_unwritable_folder_is_reported_as_the_kernel_refuses_it(tmp_path, monkeypatch, code, words):
    # root ignores permission bits, so the refusal is simulated where the check meets it: creating the temporary
    def refuse(path, mode="r", *a, **k):
        raise OSError(code, os.strerror(code), str(path))

    monkeypatch.setattr(outputs, "open", refuse, raising=False)
    with pytest.raises(OutputError, match=rf"x.toml: cannot write \(-o\): {words}$"):
        OutputSet().add(tmp_path / "x.toml", "-o")


def test_an_immutable_earlier_file_is_refused_up_front_and_left_alone(tmp_path, chattr):
    target = tmp_path / "map.mcap"
    target.write_text("earlier")
    chattr("+i", target)
    try:
        with pytest.raises(OutputError, match=r"map.mcap: cannot write \(-o\): operation not permitted \(an immutable"):
            OutputSet().add(target, "-o")
        assert target.read_text() == "earlier" and _files(tmp_path) == ["map.mcap"]
    finally:
        subprocess.run(["chattr", "-i", str(target)], check=False)


def test_an_immutable_folder(tmp_path, chattr):
    folder = tmp_path / "locked"
    folder.mkdir()
    chattr("+i", folder)
    try:
        with pytest.raises(OutputError, match=r"x.png: cannot write \(--plot\): operation not permitted"):
            OutputSet().add(folder / "x.png", "--plot")
    finally:
        subprocess.run(["chattr", "-i", str(folder)], check=False)


def test_a_failed_rename_puts_the_replaced_files_back(tmp_path, monkeypatch):
    (tmp_path / "a.npz").write_text("earlier A")
    (tmp_path / "b.mcap").write_text("earlier B")
    real = os.replace

    def replace(src, dst):
        if str(dst).endswith("b.mcap") and ".tmp" in str(src):
            raise OSError(errno.EROFS, "Read-only file system", str(dst))
        return real(src, dst)

    monkeypatch.setattr(outputs.os, "replace", replace)
    with pytest.raises(OutputError, match=r"b.mcap: cannot write \(-o\): read-only file system"):
        with OutputSet() as outs:
            outs.add(tmp_path / "a.npz", "-o").write_text("new A")
            outs.add(tmp_path / "b.mcap", "-o").write_text("new B")
            outs.add(tmp_path / "c.png", "--plot").write_text("new C")
    assert (tmp_path / "a.npz").read_text() == "earlier A"
    assert (tmp_path / "b.mcap").read_text() == "earlier B"
    assert _files(tmp_path) == ["a.npz", "b.mcap"]


def test_a_writers_message_names_the_users_file(tmp_path):
    from factorwind.errors import FlightLogError

    with pytest.raises(FlightLogError, match=r"^.*/x.mcap: bad$"):
        with OutputSet() as outs:
            tmp = outs.add(tmp_path / "x.mcap", "-o")
            raise FlightLogError(f"{tmp}: bad")


def test_drop_withdraws_an_output_not_produced(tmp_path):
    with OutputSet() as outs:
        outs.add(tmp_path / "a.png").write_text("A")
        outs.add(tmp_path / "b.png")
        outs.drop(tmp_path / "b.png")
    assert _files(tmp_path) == ["a.png"]
