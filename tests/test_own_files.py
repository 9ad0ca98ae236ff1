"""motionscope's own files: format-tagged npz archives and user-written JSON, refused with a
message that names the file and the problem."""

from __future__ import annotations

import numpy as np
import pytest

from motionscope.engine.io import read_json, read_json_lines, read_tagged_npz


class Refused(ValueError):
    pass


def test_a_tagged_archive_is_read_when_its_format_and_version_fit(tmp_path):
    path = tmp_path / "h.npz"
    np.savez(path, format=np.array("motionscope-x"), version=np.array(2), values=np.arange(3))
    data = read_tagged_npz(path, "motionscope-x", 2, Refused, "x file")
    assert data["values"].tolist() == [0, 1, 2]
    with pytest.raises(Refused, match=f"{path}: x file version 2 is newer than 1"):
        read_tagged_npz(path, "motionscope-x", 1, Refused, "x file")
    with pytest.raises(Refused, match=f"{path}: not a motionscope y file \\(no format='motionscope-y'\\)"):
        read_tagged_npz(path, "motionscope-y", 2, Refused, "y file")
    with pytest.raises(Refused, match="missing.npz: x file not found"):
        read_tagged_npz(tmp_path / "missing.npz", "motionscope-x", 2, Refused, "x file")
    (tmp_path / "cut.npz").write_bytes(path.read_bytes()[:40])
    with pytest.raises(Refused, match="cut.npz: not a readable x file"):
        read_tagged_npz(tmp_path / "cut.npz", "motionscope-x", 2, Refused, "x file")


def test_a_fit_history_from_a_newer_motionscope_is_refused(tmp_path):
    from motionscope.engine.fitting.history import FORMAT, HistoryFormatError, load_history

    path = tmp_path / "walk.history.npz"
    np.savez(path, format=np.array(FORMAT), version=np.array(99))
    with pytest.raises(HistoryFormatError, match="fit history version 99 is newer"):
        load_history(path)


def test_json_files_name_the_file_and_line(tmp_path):
    good = tmp_path / "a.json"
    good.write_text('{"x": 1}')
    assert read_json(good, Refused) == {"x": 1}
    bad = tmp_path / "b.json"
    bad.write_text('{"x": 1,\n}')
    with pytest.raises(Refused, match=f"{bad}: not valid JSON \\(.*line 2\\)"):
        read_json(bad, Refused)
    binary = tmp_path / "c.json"
    binary.write_bytes(b"\xff\xfe{}")
    with pytest.raises(Refused, match=f"{binary}: not a UTF-8 text file"):
        read_json(binary, Refused)
    with pytest.raises(Refused, match="nothing.json: cannot read"):
        read_json(tmp_path / "nothing.json", Refused)
    lines = tmp_path / "d.jsonl"
    lines.write_text('# a comment\n{"a": 1}\n\n{"b": 2}\n')
    assert read_json_lines(lines, Refused, comments=True) == [(2, {"a": 1}), (4, {"b": 2})]
    with pytest.raises(Refused, match=f"{lines}:1: not valid JSON"):
        read_json_lines(lines, Refused)
