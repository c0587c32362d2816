"""The ``luxel`` command line: info, render (single frame, sequences), demo, errors."""

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import luxel
from luxel.cli import main


def _xyz(path, frames=3, n=40, seed=0):
    rng = np.random.default_rng(seed)
    with open(path, "w") as fh:
        for k in range(frames):
            p = rng.uniform(-5, 5, (n, 3))
            fh.write(f"{n}\nframe {k}\n")
            for i, q in enumerate(p):
                fh.write(f"{'C' if i % 2 else 'O'} {q[0]:.5f} {q[1]:.5f} {q[2]:.5f}\n")
    return path


def test_info(tmp_path, capsys):
    f = _xyz(tmp_path / "a.xyz")
    assert main(["info", str(f), "--radius", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "frames      3" in out and "particles   40" in out
    assert "radii       0.5 .. 0.5" in out
    assert "C (20)" in out and "O (20)" in out


def test_render_single_and_npy(tmp_path, capsys):
    f = _xyz(tmp_path / "a.xyz")
    png = tmp_path / "out.png"
    npy = tmp_path / "out.npy"
    rc = main(["render", str(f), "--radius", "0.8", "--size", "64x48", "-o", str(png),
               "--npy", str(npy), "--shading", "phong", "--aa", "1", "--threads", "1", "-q"])
    assert rc == 0
    im = np.asarray(Image.open(png))
    lin = np.load(npy)
    assert im.shape == (48, 64, 3) and lin.shape == (48, 64, 3) and lin.dtype == np.float32
    assert (lin < 0.99).any()  # something was drawn on the white background


def test_render_sequence_and_colors(tmp_path, capsys):
    f = _xyz(tmp_path / "a.xyz")
    pattern = str(tmp_path / "seq" / "f_%03d.png")
    rc = main(["render", str(f), "--frames", "0:3", "--size", "32x32", "-o", pattern,
               "--color-by", "type", "--aa", "1", "-q"])
    assert rc == 0
    assert sorted(p.name for p in (tmp_path / "seq").iterdir()) == ["f_000.png", "f_001.png", "f_002.png"]
    rc = main(["render", str(f), "--frame", "2", "--size", "32x32", "-o", str(tmp_path / "c.png"),
               "--color", "1,0,0", "--eye", "0,-40,0", "--target", "0,0,0", "--fov", "20", "-q"])
    assert rc == 0
    img = np.asarray(Image.open(tmp_path / "c.png")).astype(int)
    fg = img.sum(axis=2) < 3 * 250
    assert fg.any() and np.all(img[fg][:, 0] >= img[fg][:, 1])  # red particles


@pytest.mark.parametrize("args, code, msg", [
    (["render", "MISSING.xyz"], 1, "MISSING.xyz"),
    (["render", "{f}", "--size", "big"], 2, "--size"),
    (["render", "{f}", "--frames", "7"], 2, "out of range"),
    (["render", "{f}", "--color-by", "nope", "-o", "{tmp}/x.png"], 1, "no attribute 'nope'"),
    (["render", "{f}", "--eye", "1,2"], 2, "--eye"),
    (["info", "{junk}"], 1, "junk.bin"),
])
def test_errors_are_one_line(tmp_path, capsys, args, code, msg):
    f = _xyz(tmp_path / "a.xyz")
    junk = tmp_path / "junk.bin"
    junk.write_bytes(np.random.default_rng(0).bytes(500))
    args = [a.format(f=f, tmp=tmp_path, junk=junk) for a in args]
    try:
        rc = main(args + ["-q"])
    except SystemExit as e:
        rc = e.code
    err = capsys.readouterr().err
    assert rc == code
    assert msg in err
    assert "Traceback" not in err
    assert len([line for line in err.splitlines() if line.strip()]) <= 2


def test_verbose_shows_traceback(tmp_path, capsys):
    assert main(["info", str(tmp_path / "nope.xyz"), "-v"]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_console_script_demo(tmp_path):
    exe = [sys.executable, "-m", "luxel.cli"]
    r = subprocess.run(exe + ["demo", "-o", str(tmp_path / "demo"), "--threads", "2",
                              "--no-view", "-q"],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    pngs = sorted((tmp_path / "demo").glob("*.png"))
    assert len(pngs) == 6
    assert all(str(p.resolve()) in r.stdout for p in pngs)
    im = np.asarray(Image.open(pngs[0]))
    assert im.shape == (768, 1024, 3)
    st = luxel.open(tmp_path / "demo" / "cracked_block.zarr")
    assert st.plt_status(0)["complete"] and {"pca8", "vq4"} <= set(st.reps(0))
    # The PLT image is lit by the bake: brighter faces, darker crack, nothing black outside.
    plt = np.asarray(Image.open(tmp_path / "demo" / "cracked_block_plt_raw.png")).astype(float)
    assert plt.std() > 10


def test_commands_are_modules_with_add_parser_and_run():
    import importlib

    import luxel.cli as cli

    for name in cli.COMMANDS:
        mod = importlib.import_module(f"luxel.cli.{name}")
        assert callable(mod.add_parser) and callable(mod.run), name
    sub = next(a for a in cli.parser()._actions if a.dest == "command")
    assert list(sub.choices)[:len(cli.COMMANDS)] == list(cli.COMMANDS)


def test_optional_command_may_be_absent(monkeypatch, capsys):
    import luxel.cli as cli

    monkeypatch.setattr(cli, "OPTIONAL_COMMANDS", ("no_such_command",))
    sub = next(a for a in cli.parser()._actions if a.dest == "command")
    assert "no_such_command" not in sub.choices and "render" in sub.choices
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and "luxel" in capsys.readouterr().out


def test_interrupt_seen_through_numba_system_error():
    # numba turns a Ctrl-C that lands while a parallel kernel is entered into a SystemError
    # caused by the KeyboardInterrupt; the CLI must still exit as interrupted (130).
    from luxel.cli._util import interrupted

    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as ki:
            raise SystemError("returned a result with an exception set") from ki
    except SystemError as exc:
        assert interrupted(exc)
    assert not interrupted(SystemError("something else"))
    assert interrupted(KeyboardInterrupt())


def test_main_exits_130_on_numba_interrupt_and_reraises_other_system_errors(monkeypatch):
    import luxel.cli as cli

    def numba_interrupt(args):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as ki:
            raise SystemError("returned a result with an exception set") from ki

    def other(args):
        raise SystemError("a real bug")

    for fn, expect in ((numba_interrupt, 130), (other, None)):
        mods = cli._modules()
        monkeypatch.setattr(mods["info"], "run", fn)
        monkeypatch.setattr(cli, "_modules", lambda mods=mods: mods)
        if expect is None:
            with pytest.raises(SystemError, match="a real bug"):
                cli.main(["info", "x.xyz"])
        else:
            assert cli.main(["info", "x.xyz"]) == expect
