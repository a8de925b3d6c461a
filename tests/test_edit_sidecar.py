"""Tests for ikviewer.edit.sidecar: the edit saved beside the clip, read back, reused by
`ikviewer edit --edits` and `ikviewer view --edits`, atomic and never over an opened file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import mocap_file

from ikviewer.cli import main
from ikviewer.edit.commands import add_key, add_plants
from ikviewer.edit.data import Edit, Key, KeyGoal, Plant, read_edit
from ikviewer.edit.plants import detect_plants
from ikviewer.edit.recovery import Recovery
from ikviewer.edit.session import EditSession
from ikviewer.edit.sidecar import (
    find_saved_edit,
    read_saved_edit,
    save_clip_with_edit,
    sidecar_path,
    write_saved_edit,
)
from ikviewer.errors import UsageError
from ikviewer.formats.clips import Clip


def _walk() -> tuple[Path, Path]:
    return mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc")


def _edited_session(tmp_path: Path) -> EditSession:
    asf, amc = _walk()
    clip = Clip.open(asf, amc)
    out = tmp_path / "walk_edited.amc"
    session = EditSession(clip, out=out,
                          recovery=Recovery(clip.source.inputs, out, interval_s=0.0))
    tip = session.original_fk.end_world[clip.index(200), clip.skeleton.index("rhand")]
    key = Key(200, 20, 20, (KeyGoal("rhand", position=tuple(tip + [1.5, 2.0, 0.0])),))
    session.do(add_key(session.edit, key))
    session.do(add_plants(session.edit, detect_plants(clip, ["lfoot", "rfoot"])[:2]))
    return session


def test_sidecar_path_is_the_clip_name_with_ikedit_json() -> None:
    """walk_edited.amc -> walk_edited.ikedit.json in the same folder."""
    assert sidecar_path("/a/b/walk_edited.amc") == Path("/a/b/walk_edited.ikedit.json")
    assert sidecar_path("x.y.bvh") == Path("x.y.ikedit.json")


def test_session_save_writes_the_edit_beside_the_clip_and_it_reads_back(tmp_path: Path) -> None:
    """Saving writes NAME.ikedit.json holding the same keys and plants and the source files."""
    session = _edited_session(tmp_path)
    written = session.save()
    sidecar = find_saved_edit(written)
    assert sidecar == tmp_path / "walk_edited.ikedit.json"
    saved = read_saved_edit(sidecar)
    assert saved.edit == session.edit
    assert saved.source == tuple(p.resolve() for p in session.clip.source.inputs)
    assert saved.source_exists()
    assert saved.summary() == "1 key, 2 plants"
    raw = json.loads(sidecar.read_text())
    assert set(raw["source"]) == {"file", "motion"}
    assert not Path(raw["source"]["file"]).is_absolute()  # relative: the folder can move
    assert not list(tmp_path.glob(".*.tmp"))  # atomic: no temporary left behind


def test_cli_edit_with_the_sidecar_rebuilds_the_saved_clip(tmp_path: Path, capsys) -> None:
    """`ikviewer edit --edits NAME.ikedit.json` on the source gives the saved clip again."""
    session = _edited_session(tmp_path)
    written = session.save()
    asf, amc = _walk()
    again = tmp_path / "again.amc"
    code = main(["edit", str(asf), "--motion", str(amc), "--edits",
                 str(sidecar_path(written)), "--out", str(again), "--json"])
    assert code in (0, 1)
    report = json.loads(capsys.readouterr().out)
    assert report["changed_frames"] > 0
    saved = Clip.open(asf, written).values
    rebuilt = Clip.open(asf, again).values
    assert np.max(np.abs(saved - rebuilt)) < 1e-3  # both written with AMC's 6 decimals
    assert np.max(np.abs(saved - session.clip.original)) > 0.01  # and the edit is there


def test_empty_edit_writes_no_sidecar_and_removes_a_stale_one(tmp_path: Path) -> None:
    """Saving with no keys or plants leaves no NAME.ikedit.json describing another edit."""
    session = _edited_session(tmp_path)
    written = session.save()
    assert sidecar_path(written).is_file()
    while session.undo():
        pass
    assert session.edit.is_empty
    session.save()
    assert not sidecar_path(written).exists()


def test_sidecar_never_replaces_an_opened_file(tmp_path: Path) -> None:
    """A sidecar path that is an opened file is refused, and the file is untouched."""
    opened = tmp_path / "walk.ikedit.json"
    opened.write_text("{}")
    edit = Edit(plants=(Plant("lfoot", 1, 10),))
    with pytest.raises(UsageError, match="refusing to overwrite"):
        write_saved_edit(tmp_path / "walk.amc", edit, protect=(opened,))
    assert opened.read_text() == "{}"


def test_save_clip_with_edit_says_the_clip_was_saved_when_the_sidecar_fails(
        tmp_path: Path) -> None:
    """A folder in the sidecar's place: the clip is written and the message says so."""
    session = _edited_session(tmp_path)
    (tmp_path / "blocked.ikedit.json").mkdir()
    with pytest.raises(UsageError, match="saved .*blocked.amc, but not its edit"):
        save_clip_with_edit(session.clip, session.edit, tmp_path / "blocked.amc")
    assert (tmp_path / "blocked.amc").is_file()


def test_bad_source_is_refused_with_the_path(tmp_path: Path) -> None:
    """A sidecar whose source is not a path object fails with a message naming the file."""
    path = tmp_path / "x.ikedit.json"
    path.write_text(json.dumps({"keys": [], "plants": [], "source": {"file": 3}}))
    with pytest.raises(UsageError, match=r"x\.ikedit\.json: source"):
        read_saved_edit(path)
    path.write_text(json.dumps({"plants": [], "source": {"file": "a.asf", "extra": 1}}))
    with pytest.raises(UsageError, match="unknown field 'extra'"):
        read_saved_edit(path)


def test_plain_edits_file_reads_with_no_source(tmp_path: Path) -> None:
    """An EDITS.json without "source" is a saved edit too (source ()), and read_edit reads a
    sidecar (the `edit --edits` reader)."""
    path = tmp_path / "e.json"
    path.write_text(json.dumps({"plants": [{"bone": "lfoot", "frames": [1, 5]}]}))
    saved = read_saved_edit(path)
    assert saved.source == () and not saved.source_exists()
    sidecar = write_saved_edit(tmp_path / "w.amc", saved.edit,
                               source=(tmp_path / "a.asf", tmp_path / "b.amc"))
    assert read_edit(str(sidecar)) == saved.edit
    assert read_saved_edit(sidecar).source == ((tmp_path / "a.asf").resolve(),
                                               (tmp_path / "b.amc").resolve())
