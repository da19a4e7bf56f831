"""Program names fitted to the controller stay unique: cut, then a hash of the whole id."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from gluekit_plugins.posts._common import sanitize_name, short_hash
from gluekit_plugins.posts.abb_rapid import plugin as abb
from gluekit_plugins.posts.fanuc_ls import plugin as fanuc
from gluekit_plugins.posts.kuka_krl import plugin as kuka
from gluekit_testkit.parsers import parse_krl, parse_ls, parse_rapid

from gluekit.api import RunContext

LONG = "PANEL_2026_12_16_LINE_A_STATION_3_ZSTR_"
POSTS = {"fanuc_ls": fanuc, "kuka_krl": kuka, "abb_rapid": abb}
NAME_RULES = {
    "fanuc_ls": r"[A-Z][A-Z0-9_]*",
    "kuka_krl": r"[A-Za-z][A-Za-z0-9_]*",
    "abb_rapid": r"[A-Za-z][A-Za-z0-9_]*",
}


def _parsed_name(post: str, files: dict[str, str]) -> str:
    (stem,) = {Path(n).stem for n in files}
    if post == "fanuc_ls":
        return parse_ls(files[f"{stem}.LS"]).name
    if post == "kuka_krl":
        return parse_krl(files[f"{stem}.src"], files[f"{stem}.dat"]).name
    return parse_rapid(files[f"{stem}.mod"]).name


@pytest.mark.parametrize("post", sorted(POSTS))
@pytest.mark.parametrize("limit", [8, 24])
def test_long_ids_that_differ_at_the_end_get_two_names(post, limit, robot_paths, tmp_path) -> None:
    plugin = POSTS[post]
    params = plugin.params(max_name_chars=limit)
    names = []
    for sid in (LONG + "001", LONG + "002"):
        ctx = RunContext(out_dir=tmp_path / sid)
        prog = plugin.run(robot_paths, params, ctx)
        assert prog.name == plugin.extras["program_name"](sid, params)  # what the batch checks
        assert len(prog.name) <= limit and re.fullmatch(NAME_RULES[post], prog.name)
        assert _parsed_name(post, prog.files) == prog.name
        names.append(prog.name)
    assert names[0] != names[1]
    # the cut keeps the start of the id and ends in "_" + 4 base-36 characters of its hash
    for name, sid in zip(names, (LONG + "001", LONG + "002"), strict=True):
        stem, tag = name.rsplit("_", 1)
        assert sid.upper().startswith(stem.upper()) and len(tag) == 4
        assert tag.upper() == short_hash(sid if post != "fanuc_ls" else sid.upper())


def test_names_that_fit_are_unchanged_and_the_rule_is_shared() -> None:
    assert sanitize_name("panel-07 A", max_chars=36) == "PANEL_07_A"
    assert sanitize_name(LONG + "001", max_chars=len(LONG) + 3) == LONG + "001"
    cut = sanitize_name(LONG + "001", max_chars=len(LONG) + 2)
    assert len(cut) == len(LONG) + 2 and cut != sanitize_name(LONG + "002", max_chars=len(LONG) + 2)
    assert sanitize_name("end", max_chars=24, upper=False, reserved=frozenset({"END"})) == "end_p"
    # the extras and the posts agree with the one rule
    assert fanuc.extras["program_name"](LONG + "001", fanuc.params(max_name_chars=8)) == (
        sanitize_name(LONG + "001", max_chars=8)
    )
    assert kuka.extras["program_name"]("end", kuka.params()) == "end_p"


def test_subprogram_names_are_unique_per_scan(robot_paths, tmp_path) -> None:
    params = fanuc.params(max_lines=60, max_name_chars=8)
    subs = []
    for sid in (LONG + "001", LONG + "002"):
        prog = fanuc.run(robot_paths, params, RunContext(out_dir=tmp_path / sid))
        assert len(prog.files) > 2 and all(len(Path(n).stem) <= 8 for n in prog.files)
        subs.append(set(prog.files) - {f"{prog.name}.LS"})
    assert not subs[0] & subs[1]
