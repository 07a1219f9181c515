"""Output folders: the toolkit writes only its own files, each folder whole or not at all.

The rules are those of :mod:`adrc_design.outputs`: a missing, empty or own folder (exactly a
previous run of the same command, as its marker lists) is written whole; anything else is refused
before any work unless ``--force``, which writes the command's files and touches nothing else;
links are followed; modes follow the umask; an unwritable parent is refused at once; concurrent
writers end with one whole result and no leftovers.
"""

from __future__ import annotations

import contextlib
import io
import json
import multiprocessing
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from adrc_design.cli import main
from adrc_design.errors import InvalidParameterError
from adrc_design.outputs import MARKER, atomic_dir, check_output_dir, output_state


def _write(folder: Path, files: dict) -> None:
    for name, text in files.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(text)


def _run_in(folder, verb="simulate", force=False, files=None, **kw):
    with atomic_dir(folder, verb=verb, force=force, **kw) as tmp:
        _write(tmp, files or {"result.json": "{}"})


def _tree(folder: Path) -> dict:
    """Every entry below ``folder`` (files with their text), links as links."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for n in dirs + files:
            p = Path(root) / n
            rel = str(p.relative_to(folder))
            if p.is_symlink():
                out[rel] = ("link", os.readlink(p))
            elif p.is_file():
                out[rel] = p.read_text(errors="replace")
            else:
                out[rel] = "dir"
    return out


def _marker(folder: Path) -> dict:
    return json.loads((folder / MARKER).read_text())


def _cli(argv):
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own usage errors
            code = exc.code
    return code, err.getvalue(), time.perf_counter() - t0


def _refused(argv, *words):
    code, err, seconds = _cli(argv)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, (argv, code, err)
    assert len(lines) == 1, lines
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert seconds < 2.0, f"refused after {seconds:.1f} s, not before the work"
    return lines[0]


@pytest.fixture(scope="module", autouse=True)
def _imports_done():
    """Each verb's imports (numba, matplotlib, ...) done once, so that a refusal's time measures
    the check, not a loaded machine's imports: every call here is refused before any work."""
    for argv in (["simulate", "--seed", "-1"], ["tune", "--force"], ["population", "--force"],
                 ["report", "--out", ""], ["export", "--lang", "c", "--h", "1e-8", "--out", ""]):
        assert _cli(argv)[0] == 2, argv


@pytest.fixture
def umask027():
    old = os.umask(0o027)
    try:
        yield
    finally:
        os.umask(old)


# ----------------------------------------------------------------------------- the rules
def test_missing_folder_is_created_whole_with_the_umask_modes(tmp_path, umask027):
    target = tmp_path / "new" / "deeper"
    _run_in(target, files={"a.txt": "1", "figures/f.png": "2"})
    assert _tree(target) == {MARKER: (target / MARKER).read_text(), "a.txt": "1",
                             "figures": "dir", "figures/f.png": "2"}
    m = _marker(target)
    assert m["verb"] == "simulate" and m["files"] == ["a.txt", "figures/f.png"]
    assert m["folders"] == ["figures"] and m["version"]
    # 0o777 & ~0o027 for folders (also the created parent), 0o666 & ~0o027 for files
    for d in (tmp_path / "new", target, target / "figures"):
        assert d.stat().st_mode & 0o777 == 0o750, d
    for f in (target / "a.txt", target / "figures" / "f.png", target / MARKER):
        assert f.stat().st_mode & 0o777 == 0o640, f
    assert sorted(p.name for p in (tmp_path / "new").iterdir()) == ["deeper"]


def test_empty_folder_is_written(tmp_path):
    target = tmp_path / "empty"
    target.mkdir()
    assert output_state(target, "report").kind == "empty"
    _run_in(target, verb="report")
    assert output_state(target, "report").kind == "own"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"]


def test_previous_run_of_the_same_verb_is_replaced_whole(tmp_path):
    target = tmp_path / "out"
    _run_in(target, files={"old.png": "old", "figures/gone.png": "g", "result.json": "1"})
    assert output_state(target, "simulate").kind == "own"
    _run_in(target, files={"result.json": "2"})
    assert sorted(_tree(target)) == [MARKER, "result.json"]  # no stale figure of the old run
    assert (target / "result.json").read_text() == "2"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no .out.old-* / .out.tmp-*


@pytest.mark.parametrize("case", ["user file", "other verb", "unlisted file", "unlisted folder",
                                  "bad marker", "marker leaving the folder", "link inside"])
def test_anything_else_is_refused_and_left_alone(tmp_path, case):
    target = tmp_path / "out"
    if case == "user file":
        target.mkdir()
        _write(target, {"src/main.c": "int main;"})
        entry = "src/"
    elif case == "other verb":
        _run_in(target, verb="export", files={"adrc.h": "h"})
        entry = MARKER
    elif case == "unlisted file":
        _run_in(target)
        _write(target, {"notes.txt": "mine"})
        entry = "notes.txt"
    elif case == "unlisted folder":
        _run_in(target, files={"figures/a.png": "a"})
        _write(target, {"figures/mine/x": "mine"})
        entry = "figures/mine/"
    elif case == "bad marker":
        target.mkdir()
        _write(target, {MARKER: "{not json", "a.txt": "a"})
        entry = MARKER
    elif case == "marker leaving the folder":
        # a marker that lists a file outside the folder is not the toolkit's: nothing outside
        # is ever attributed to (or removed for) a run
        _write(tmp_path, {"outside.txt": "keep"})
        target.mkdir()
        (target / MARKER).write_text(json.dumps({
            "format": "adrc-design output folder", "verb": "simulate", "files": ["../outside.txt"],
            "folders": [], "later": []}))
        entry = MARKER
    else:
        _run_in(target)
        os.symlink(tmp_path, target / "up")
        entry = "up"
    before = _tree(tmp_path)
    with pytest.raises(InvalidParameterError) as exc:
        check_output_dir(target, "--out", verb="simulate")
    msg = str(exc.value)
    assert "\n" not in msg and repr(str(target)) in msg and entry in msg, msg
    assert "--force" in msg
    with pytest.raises(InvalidParameterError):
        _run_in(target)
    assert _tree(tmp_path) == before  # nothing written, nothing removed
    # with force: our files are written, the previous run's others removed, the rest stays
    st = output_state(target, "simulate")
    stale = {f"out/{f}" for f in st.own_files} if st.verb == "simulate" else set()
    _run_in(target, force=True, files={"result.json": "new"})
    after = _tree(tmp_path)
    for rel, v in before.items():
        if rel in stale - {"out/result.json"}:
            assert rel not in after, rel
        elif rel not in (f"out/{MARKER}", "out/result.json"):
            assert after.get(rel) == v, rel
    assert after["out/result.json"] == "new"
    assert _marker(target)["files"] == ["result.json"]


def test_force_removes_only_the_stale_files_its_previous_run_wrote(tmp_path):
    target = tmp_path / "out"
    _run_in(target, files={"fig_a.png": "a", "fig_b.png": "b", "old/x.png": "x"})
    _write(target, {"main.c": "user", "old/user.txt": "user"})
    _run_in(target, force=True, files={"fig_a.png": "A"})
    assert _tree(target) == {MARKER: (target / MARKER).read_text(), "fig_a.png": "A",
                             "main.c": "user", "old": "dir", "old/user.txt": "user"}
    assert _marker(target)["files"] == ["fig_a.png"]
    # another verb's files are never removed, even with force
    _run_in(target, verb="export", force=True, files={"adrc.h": "h"})
    assert (target / "fig_a.png").read_text() == "A" and (target / "adrc.h").exists()
    assert not any(p.name.startswith(".adrc-design-tmp-") for p in target.iterdir())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_force_into_a_folder_whose_name_is_taken_by_a_folder_is_one_error(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    (target / "result.json").mkdir()  # a folder where the command writes a file
    with pytest.raises(InvalidParameterError, match="in the way"):
        _run_in(target, force=True)
    assert sorted(_tree(target)) == ["result.json"]


@pytest.mark.parametrize("where", ["body", "swap"])
@pytest.mark.parametrize("force", [False, True])
def test_an_interrupted_run_leaves_the_old_folder_as_it_was(tmp_path, monkeypatch, where, force):
    target = tmp_path / "out"
    _run_in(target, files={"result.json": "old", "fig.png": "old"})
    if force:
        _write(target, {"mine.txt": "mine"})
    before = _tree(tmp_path)
    if where == "swap":  # Ctrl-C at the last moment, as the folder is put in place
        import adrc_design.outputs as outputs

        def interrupted(*a, **k):
            raise KeyboardInterrupt

        monkeypatch.setattr(outputs, "_swap", interrupted)
        monkeypatch.setattr(outputs, "_move_in", interrupted)
    with pytest.raises(KeyboardInterrupt):
        with atomic_dir(target, verb="simulate", force=force) as tmp:
            _write(tmp, {"result.json": "half"})
            if where == "body":
                raise KeyboardInterrupt
    assert _tree(tmp_path) == before  # no temporary folder beside or inside it


def test_an_exception_in_a_new_folder_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError):
        with atomic_dir(tmp_path / "a" / "b", verb="report") as tmp:
            _write(tmp, {"x": "1"})
            raise RuntimeError("failed")
    assert list(tmp_path.iterdir()) == []  # the parents it created are gone too


# ----------------------------------------------------------------------------- --out .
def test_out_dot_in_a_folder_with_other_files_is_refused_by_every_verb(tmp_path, monkeypatch):
    p = tmp_path / "p"
    _write(p, {"src/main.c": "x\n"})
    monkeypatch.chdir(p)
    for argv in (["simulate", "--quiet"], ["report", "--quiet"], ["tune", "--quiet"],
                 ["export", "--lang", "c", "--h", "1e-8", "--quiet"],
                 ["population", "--n", "2", "--duration", "2e-5", "--quiet"]):
        _refused([*argv, "--out", "."], "--out '.'", "'src/'", "--force")
        assert _tree(tmp_path) == {"p": "dir", "p/src": "dir", "p/src/main.c": "x\n"}, argv


def test_out_dot_is_written_in_place_never_renamed(tmp_path, monkeypatch):
    """The shell's folder keeps its identity (a rename would leave the shell in a deleted one):
    an own or empty folder is written in place, stale files of its run removed."""
    p = tmp_path / "p"
    p.mkdir()
    ino = p.stat().st_ino
    monkeypatch.chdir(p)
    _run_in(".", files={"a.png": "1", "b.png": "1"})
    _run_in(".", files={"a.png": "2"})
    assert p.stat().st_ino == ino and Path.cwd().samefile(p)
    assert sorted(_tree(p)) == [MARKER, "a.png"] and (p / "a.png").read_text() == "2"
    _write(p, {"src/main.c": "x"})
    _run_in(".", force=True, files={"a.png": "3"})
    assert (p / "src" / "main.c").read_text() == "x" and p.stat().st_ino == ino
    assert sorted(q.name for q in tmp_path.iterdir()) == ["p"]


# ----------------------------------------------------------------------------- links
@pytest.mark.parametrize("existing", [False, True])
def test_a_symlink_is_followed_and_stays_a_link(tmp_path, existing):
    real = tmp_path / "data" / "results"
    if existing:
        _run_in(real, files={"stale.png": "s"})
    else:
        (tmp_path / "data").mkdir()
    link = tmp_path / "results"
    os.symlink(real, link)
    _run_in(link, files={"result.json": "new"})
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert sorted(_tree(real)) == [MARKER, "result.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data", "results"]
    assert sorted(p.name for p in (tmp_path / "data").iterdir()) == ["results"]


def test_a_link_to_a_file_or_a_loop_is_refused(tmp_path):
    (tmp_path / "f").write_text("")
    os.symlink(tmp_path / "f", tmp_path / "to_file")
    os.symlink(tmp_path / "loop", tmp_path / "loop")
    with pytest.raises(InvalidParameterError, match="exists and is not a folder"):
        check_output_dir(tmp_path / "to_file", verb="simulate")
    with pytest.raises(InvalidParameterError, match="--out .*loop"):
        check_output_dir(tmp_path / "loop", verb="simulate")


# ----------------------------------------------------------------------------- unwritable parent
@contextlib.contextmanager
def _unwritable(folder: Path):
    """``folder`` refuses new entries, for root too (immutable) or by its mode otherwise."""
    if os.geteuid() == 0:
        if shutil.which("chattr") is None or subprocess.run(
                ["chattr", "+i", str(folder)], capture_output=True).returncode != 0:
            pytest.skip("running as root, where only an immutable folder refuses writes, and "
                        "chattr +i is not available here")
        try:
            yield
        finally:
            subprocess.run(["chattr", "-i", str(folder)], check=True)
    else:
        folder.chmod(0o555)
        try:
            yield
        finally:
            folder.chmod(0o755)


def test_an_unwritable_parent_is_refused_before_any_work(tmp_path):
    """The folder itself is writable; the rename that puts the new one in place happens in the
    parent, which refuses it: checked first, not after the work."""
    parent = tmp_path / "parent"
    target = parent / "out"
    target.mkdir(parents=True)
    with _unwritable(parent):
        with pytest.raises(InvalidParameterError, match="cannot create files in .*parent"):
            check_output_dir(target, verb="simulate")
        t0 = time.perf_counter()
        line = _refused(["simulate", "--quiet", "--out", str(target)], "--out", "parent")
        assert time.perf_counter() - t0 < 2.0, line
        # a new folder below it, too
        with pytest.raises(InvalidParameterError, match="cannot create files"):
            check_output_dir(parent / "new", verb="simulate")
    assert sorted(p.name for p in parent.iterdir()) == ["out"]


# ----------------------------------------------------------------------------- bad --out / --force
_VERBS = {"simulate": ["simulate", "--quiet"], "report": ["report", "--quiet"],
          "tune": ["tune", "--quiet"], "export": ["export", "--lang", "c", "--h", "1e-8"],
          "population": ["population", "--n", "2", "--duration", "2e-5", "--quiet"]}


@pytest.mark.parametrize("verb", sorted(_VERBS))
@pytest.mark.parametrize("kind", ["empty string", "file", "below a file", "proc", "loop",
                                  "too long", "other verb", "force=value"])
def test_bad_out_answers_exit_2_in_one_line(tmp_path, verb, kind):
    f = tmp_path / "file"
    f.write_text("x")
    os.symlink(tmp_path / "loop", tmp_path / "loop")
    other = tmp_path / "other"
    _run_in(other, verb="export" if verb != "export" else "simulate")
    out = {"empty string": "", "file": str(f), "below a file": str(f / "sub"),
           "proc": "/proc/adrc-out", "loop": str(tmp_path / "loop"),
           "too long": str(tmp_path / ("x" * 300)), "other verb": str(other),
           "force=value": str(tmp_path / "new")}[kind]
    extra = ["--force=yes"] if kind == "force=value" else []
    before = _tree(tmp_path)
    _refused([*_VERBS[verb], "--out", out, *extra], "--force" if extra else "--out")
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("verb", ["simulate", "tune", "population"])
def test_force_without_out_is_refused(verb):
    _refused([*_VERBS[verb], "--force"], "--force needs --out")


def test_population_force_and_resume_exclude_each_other(tmp_path):
    _refused([*_VERBS["population"], "--out", str(tmp_path / "p"), "--force", "--resume"],
             "--force and --resume")


def test_population_with_an_unreachable_scheduler_leaves_nothing(tmp_path):
    _refused([*_VERBS["population"], "--out", str(tmp_path / "new"), "--dask",
              "tcp://127.0.0.1:1", "--dask-timeout", "0.5"], "--dask")
    assert list(tmp_path.iterdir()) == []


def test_cli_export_previous_run_force_and_foreign_files(tmp_path, capsys):
    out = tmp_path / "fw"
    base = ["export", "--lang", "c", "--h", "1e-8", "--quiet", "--out", str(out)]
    assert main(base) == 0
    assert main([*base, "--prefix", "piezo"]) == 0  # its own previous run: replaced whole
    assert sorted(_tree(out)) == [MARKER, "piezo.c", "piezo.h"]
    _write(out, {"main.c": "int main(void) { return 0; }\n"})
    capsys.readouterr()
    assert main(base) == 2
    assert "'main.c'" in capsys.readouterr().err
    assert main([*base, "--force"]) == 0  # a firmware tree: its files stay, piezo.* is stale
    assert sorted(_tree(out)) == [MARKER, "adrc.c", "adrc.h", "main.c"]


# ----------------------------------------------------------------------------- concurrency
def _writer(target, ident, rounds, barrier, force):
    barrier.wait()
    try:
        for _ in range(rounds):
            with atomic_dir(target, verb="simulate", force=force) as tmp:
                for i in range(5):
                    (tmp / f"f{i}.txt").write_text(str(ident))
                (tmp / "sub").mkdir()
                (tmp / "sub" / "g.txt").write_text(str(ident))
    except BaseException as exc:  # reported to the parent through the exit status
        print(f"writer {ident}: {type(exc).__name__}: {exc}", flush=True)
        os._exit(1)
    os._exit(0)


def _fork_all(fn, args_list):
    ctx = multiprocessing.get_context("fork")
    procs = [ctx.Process(target=fn, args=a) for a in args_list]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    return [p.exitcode for p in procs]


@pytest.mark.parametrize("force", [False, True])
def test_concurrent_writers_end_with_one_whole_result(tmp_path, force):
    target = tmp_path / "out"
    if force:  # every writer writes into the folder, beside a file of the user's
        _write(target, {"mine.txt": "user"})
    n = 4
    barrier = multiprocessing.get_context("fork").Barrier(n)
    codes = _fork_all(_writer, [(target, i, 8, barrier, force) for i in range(n)])
    assert codes == [0] * n
    tree = _tree(target)
    if force:
        assert tree.pop("mine.txt") == "user"
    assert sorted(tree) == sorted([MARKER, "sub", "sub/g.txt", *(f"f{i}.txt" for i in range(5))])
    writers = {v for k, v in tree.items() if k.endswith(".txt")}
    assert len(writers) == 1  # one writer's whole result, not a mix
    assert _marker(target)["files"] == [*(f"f{i}.txt" for i in range(5)), "sub/g.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no .out.old-* / .out.tmp-*


def _cli_writer(argv, barrier):
    barrier.wait()
    code, err, _ = _cli(argv)
    if code != 0:
        print(err, flush=True)
    os._exit(code)


def test_concurrent_cli_runs_end_with_one_whole_result(tmp_path):
    out = tmp_path / "fw"
    assert _cli(["export", "--lang", "c", "--h", "1e-8", "--quiet", "--out",
                 str(tmp_path / "warm")])[0] == 0  # imports done once, before the fork
    shutil.rmtree(tmp_path / "warm")
    n = 3
    barrier = multiprocessing.get_context("fork").Barrier(n)
    argvs = [["export", "--lang", "c", "--h", "1e-8", "--quiet", "--prefix", f"p{i}", "--out",
              str(out)] for i in range(n)]
    assert _fork_all(_cli_writer, [(a, barrier) for a in argvs]) == [0] * n
    names = sorted(_tree(out))
    assert len(names) == 3 and names[0] == MARKER
    prefix = names[1].split(".")[0]
    assert names[1:] == [f"{prefix}.c", f"{prefix}.h"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fw"]


def test_every_verb_that_writes_a_folder_has_the_same_force():
    import argparse

    from adrc_design.cli import build_parser
    from adrc_design.outputs import FORCE_HELP

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for verb in _VERBS:
        acts = {o: a for a in sub.choices[verb]._actions for o in a.option_strings}
        assert "--out" in acts and acts["--force"].help == FORCE_HELP, verb
        assert acts["--force"].default is False and acts["--force"].nargs == 0, verb
