"""Atomic writes and output-path checks (uavhitch._io), and a closed stdout pipe."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from uavhitch._io import atomic_open, atomic_savefig, atomic_write, check_output_path
from uavhitch.errors import InvalidInputError

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_atomic_write_replaces_and_leaves_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "a.json"
    atomic_write(target, "one\n")
    atomic_write(target, b"two\n")
    assert target.read_text() == "two\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]


def test_a_failing_write_keeps_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "plan.json"
    target.write_text("good\n")
    with pytest.raises(RuntimeError), atomic_open(target) as handle:
        handle.write("half of a new pla")
        raise RuntimeError("disk full")
    assert target.read_text() == "good\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]


def test_write_plan_past_the_file_size_limit_keeps_the_old_plan(tmp_path: Path) -> None:
    """The audit's case: a write that fails midway must not truncate the good plan."""
    target = tmp_path / "plan.json"
    target.write_text("the good plan\n")
    code = (
        "import resource, signal, sys\n"
        "from uavhitch.plan import Plan, PlanParams, PlanNode, write_plan\n"
        "nodes = {f'g{i}': PlanNode('package', float(i), 0.0) for i in range(20000)}\n"
        "plan = Plan.build(planner='x', params=PlanParams(15.0, 600.0, 'per_leg', 1),\n"
        "                  nodes=nodes, routes={}, uavs=[], failed=[])\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (4096, resource.RLIM_INFINITY))\n"
        "try:\n"
        "    write_plan(plan, sys.argv[1])\n"
        "except OSError as exc:\n"
        "    print('failed', exc.errno)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(target)],
        capture_output=True,
        text=True,
        env=_env(),
        check=True,
    )
    assert out.stdout.startswith("failed")
    assert target.read_text() == "the good plan\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]


def test_symlink_is_followed_and_kept(tmp_path: Path) -> None:
    real = tmp_path / "real.txt"
    real.write_text("old")
    link = tmp_path / "link.txt"
    link.symlink_to(real)
    atomic_write(link, "new")
    assert link.is_symlink()
    assert real.read_text() == "new"


def test_permissions_of_the_replaced_file_are_kept(tmp_path: Path) -> None:
    target = tmp_path / "x.txt"
    target.write_text("old")
    target.chmod(0o640)
    atomic_write(target, "new")
    assert target.stat().st_mode & 0o777 == 0o640


def test_special_files_are_written_in_place() -> None:
    atomic_write(os.devnull, "discarded")
    assert Path(os.devnull).exists() and not Path(os.devnull).is_file()


def test_atomic_savefig_writes_the_format_of_the_suffix(tmp_path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    atomic_savefig(fig, tmp_path / "f.svg")
    atomic_savefig(fig, tmp_path / "f.png")
    plt.close(fig)
    assert (tmp_path / "f.svg").read_text().lstrip().startswith("<?xml")
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda d: d, "is a directory"),
        (lambda d: d / "in.toml", "is also an input"),
        (lambda d: d / "file" / "x.json", "is a file, not a folder"),
        pytest.param(
            lambda d: Path("/proc/uavhitch-x.json"),
            "cannot write in /proc",
            marks=pytest.mark.skipif(not Path("/proc/self").exists(), reason="no /proc"),
        ),
    ],
)
def test_check_output_path_refuses(make, needle: str, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    (tmp_path / "in.toml").write_text("x")
    (tmp_path / "file").write_text("x")
    with pytest.raises(InvalidInputError, match=needle):
        check_output_path(make(tmp_path), option="--out", inputs=[tmp_path / "in.toml"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "in.toml"]


def test_an_input_reached_through_a_hard_link_is_refused(tmp_path: Path) -> None:
    src = tmp_path / "g.graphml"
    src.write_text("x")
    os.link(src, tmp_path / "other.json")
    with pytest.raises(InvalidInputError, match="is also an input"):
        check_output_path(tmp_path / "other.json", option="--out", inputs=[src])


def test_a_new_folder_is_accepted_and_made_when_written(tmp_path: Path) -> None:
    out = tmp_path / "new" / "deeper" / "plan.json"
    assert check_output_path(out, option="--out") == out
    assert not (tmp_path / "new").exists()  # the check writes nothing
    atomic_write(out, "x")
    assert out.read_text() == "x"


def test_closed_stdout_pipe_is_quiet() -> None:
    """``uavhitch pricing --json | head -c 10``: exit 141, no message (as Unix tools)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "uavhitch", "pricing", "--json", "--horizon", "20000"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=_env(),
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.read(10)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 141
    assert err == ""
