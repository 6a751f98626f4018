"""The per-model import cache never hurts an import (issue 30, faults 3-7): a full or read-only
cache filesystem, damaged, edited or half-deleted entries, junk in the cache folder. The trial is the
small synthetic model (tests/io/conftest.py), so each import takes about a second."""
from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest

from physinv.io.opensim import cache, import_trial
from tests.conftest import remount_read_only, tmpfs

pytestmark = [pytest.mark.opensim]


def _import(syn, cache_dir: Path):
    """(bundle, warning texts) of the synthetic trial imported with the cache in ``cache_dir``."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = import_trial(syn["model"], syn["kin"], model_processing="none", t0=0.0, t1=1.2, kinematics_padding=None,
                           cache_dir=cache_dir)
    return out, [str(w.message) for w in caught]


def _cache(out) -> dict:
    return json.loads(str(out["provenance"]))["settings"]["model_cache"]


def _cache_notes(texts: list[str]) -> list[str]:
    return [t for t in texts if "cache" in t]


def test_a_full_cache_filesystem_does_not_fail_the_import(synthetic, tmp_path):
    with tmpfs(tmp_path / "full", "8k") as root:
        out, texts = _import(synthetic, root)
        assert out["muscle_names"].tolist() == ["two_joint", "through_axis", "coupled"]
        assert _cache(out)["status"] == "miss" and "could not write" in _cache(out)["error"]
        (note,) = _cache_notes(texts)
        assert "could not be written" in note and str(root) in note
        assert not list(root.iterdir())  # nothing half-written left behind


def _entry(root: Path) -> Path:
    (entry,) = [p for p in root.glob("model-*")]
    return entry


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


DAMAGES = {
    "model.osim truncated": lambda e: _truncate(e / "model.osim"),
    "meta.json truncated": lambda e: _truncate(e / "meta.json"),
    "meta.json is {}": lambda e: (e / "meta.json").write_text("{}"),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_damaged_entry_is_named_discarded_and_rebuilt(synthetic, tmp_path, damage):
    root = tmp_path / "cache"
    first, _ = _import(synthetic, root)
    entry = _entry(root)
    DAMAGES[damage](entry)
    second, texts = _import(synthetic, root)
    (note,) = _cache_notes(texts)
    assert str(entry) in note and "damaged" in note and "rebuilt" in note
    assert _cache(second)["status"] == "miss" and _cache(second)["written"]
    for k in ("lmt", "moment_arm", "tau_id", "param_max_isometric_force"):
        assert (first[k] == second[k]).all(), k
    third, texts = _import(synthetic, root)  # healed: a plain hit
    assert _cache(third)["status"] == "hit" and not _cache_notes(texts)
    assert [p.name for p in root.iterdir()] == [entry.name]


def test_a_complete_entry_on_a_read_only_filesystem_is_read_quietly(synthetic, tmp_path):
    with tmpfs(tmp_path / "ro", "4m") as root:
        first, _ = _import(synthetic, root)
        costs = _entry(root) / "costs.json"
        costs.unlink()  # so that the next import wants to record its costs
        remount_read_only(root)
        second, texts = _import(synthetic, root)
        assert _cache(second)["status"] == "hit" and not _cache_notes(texts)
        assert not costs.exists()
        assert (first["moment_arm"] == second["moment_arm"]).all()


def _edit_first(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


EDITS = {
    # one muscle ten times stronger: still a valid model with the same muscles
    "model.osim": ("<max_isometric_force>100</max_isometric_force>", "<max_isometric_force>1000</max_isometric_force>"),
    "meta.json": ('"q2"', '"q1"'),  # a spanned coordinate changed: still valid JSON
}


@pytest.mark.parametrize("name", list(EDITS))
def test_an_entry_edited_in_place_is_rebuilt(synthetic, tmp_path, name):
    root = tmp_path / "cache"
    first, _ = _import(synthetic, root)
    entry = _entry(root)
    _edit_first(entry / name, *EDITS[name])
    second, texts = _import(synthetic, root)
    (note,) = _cache_notes(texts)
    assert str(entry) in note and f"{name} was changed" in note
    assert _cache(second)["status"] == "miss" and _cache(second)["written"]
    assert second["param_max_isometric_force"].tolist() == [100.0, 100.0, 100.0]
    assert (first["moment_arm"] == second["moment_arm"]).all()


def test_an_entry_without_its_meta_is_rebuilt(synthetic, tmp_path):
    root = tmp_path / "cache"
    _import(synthetic, root)
    entry = _entry(root)
    (entry / "meta.json").unlink()
    second, texts = _import(synthetic, root)
    assert _cache(second)["status"] == "miss" and _cache(second)["written"]
    (note,) = _cache_notes(texts)
    assert str(entry) in note and "incomplete (no meta.json)" in note and "rebuilt" in note
    third, _ = _import(synthetic, root)
    assert _cache(third)["status"] == "hit"


def test_clear_on_a_read_only_cache_says_nothing_was_removed(synthetic, tmp_path, capsys):
    from physinv.cli import main

    with tmpfs(tmp_path / "ro", "4m") as root:
        _import(synthetic, root)
        remount_read_only(root)
        assert main(["cache", "clear", "--dir", str(root)]) == 1
        out = capsys.readouterr()
        assert "removed 0 entries" in out.out and "could not remove 1 entry" in out.err
        assert cache.is_complete(_entry(root)) and cache.check_entry(_entry(root)) is None
