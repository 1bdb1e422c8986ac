"""`warp-sph plot`: PNGs of tiny 1D/2D/3D runs, the exact Sod solution under the 1D profiles, the
totals plot, the GIF movie and the errors for a bad run directory, field or missing dependency."""

from __future__ import annotations

import contextlib
import io
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib", reason="matplotlib (the 'plot' extra) is not installed")

import matplotlib.image  # noqa: E402

from warp_sph.analysis.riemann import ExactRiemannSolution, RiemannState  # noqa: E402
from warp_sph.cli import main  # noqa: E402
from warp_sph.io.vtk import read_snapshot  # noqa: E402
from warp_sph.plot import MissingDependencyError, PlotError, load_run, map_figure, plot_run, profile_figure  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run_cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def sod_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plot_sod") / "run"
    rc, _, err = run_cli("run", str(REPO / "configs" / "sod.toml"), "--out", str(out), "--quiet",
                         "--set", "scene.resolution=50", "--set", "time.t_end=0.01", "--set", "output.interval=0.005")
    assert rc == 0, err
    return out


@pytest.fixture(scope="module")
def kh_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plot_kh") / "run"
    rc, _, err = run_cli("run", str(REPO / "configs" / "kelvin_helmholtz.toml"), "--out", str(out), "--quiet",
                         "--set", "scene.resolution=16", "--set", "output.interval=0.001", "--max-steps", "2")
    assert rc == 0, err
    return out


def assert_png(path: str | Path) -> tuple[int, int]:
    path = Path(path)
    assert path.is_file(), path
    assert path.read_bytes()[:8] == PNG_MAGIC, path
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[2] in (3, 4) and image.shape[0] > 100 and image.shape[1] > 100
    assert np.ptp(image[..., :3]) > 0  # not blank
    return image.shape[:2]


def test_1d_profiles_over_exact_solution(sod_run, tmp_path):
    summary = plot_run(sod_run, out=tmp_path / "plots")
    assert summary["dimension"] == 1 and summary["scene"] == "riemann_1d" and summary["exact_solution"]
    assert len(summary["frames"]) == 3  # t = 0, 0.005, 0.01
    for frame in summary["frames"]:
        assert frame["exact"] and Path(frame["file"]).name == f"profiles_{frame['index']:05d}.png"
        assert frame["l1_density"] is not None and frame["l1_density"] < 0.2
        assert_png(frame["file"])
    assert summary["totals"] == str(tmp_path / "plots" / "totals.png")
    assert_png(summary["totals"])
    assert summary["movie"] is None
    assert sorted(summary["files"]) == sorted(str(p) for p in (tmp_path / "plots").iterdir())


def test_1d_figure_draws_the_exact_sod_solution(sod_run):
    fig = profile_figure(sod_run, -1)
    info = fig.warp_sph_info
    assert set(info["panels"]) == {"density", "velocity", "pressure", "internal_energy"}
    assert all(panel["exact"] for panel in info["panels"].values())
    # The exact curve is an independent rebuild of Sod's solution, sampled where the line is drawn.
    sod = ExactRiemannSolution(RiemannState(1.0, 0.0, 1.0), RiemannState(0.125, 0.0, 0.1), 1.4, 0.5)
    density_axes = next(ax for ax in fig.axes if "density" in ax.get_ylabel())
    exact_lines = [line for line in density_axes.get_lines() if line.get_label() == "exact"]
    assert len(exact_lines) == 1 and exact_lines[0].get_gid() == "exact"
    x, y = exact_lines[0].get_xdata(), exact_lines[0].get_ydata()
    assert x.min() == 0.0 and x.max() == 1.0 and len(x) > 1000
    np.testing.assert_allclose(y, sod.sample(x, 0.01)[0], rtol=1e-12)
    # The SPH particles are drawn too: the live ones (not the frozen buffers) of the last snapshot.
    run = load_run(sod_run)
    positions, data, time = read_snapshot(run.entries[-1][1])
    assert time == 0.01
    sph = next(line for line in density_axes.get_lines() if line.get_label() == "SPH")
    live = data["frozen"] == 0
    np.testing.assert_array_equal(sph.get_xdata(), positions[live, 0])
    np.testing.assert_array_equal(sph.get_ydata(), data["density"][live])


def test_1d_extra_field_gets_its_own_panel(sod_run, tmp_path):
    fig = profile_figure(sod_run, 0, field="entropy")
    assert "entropy" in fig.warp_sph_info["panels"] and fig.warp_sph_info["panels"]["entropy"]["exact"]
    summary = plot_run(sod_run, field="smoothing_length", snapshots="last", out=tmp_path)
    assert [f["index"] for f in summary["frames"]] == [2]
    assert_png(summary["frames"][0]["file"])


def test_2d_density_maps_and_movie(kh_run, tmp_path):
    summary = plot_run(kh_run, movie=True, out=tmp_path)
    assert summary["dimension"] == 2 and not summary["exact_solution"]
    assert len(summary["frames"]) >= 2
    shapes = {assert_png(frame["file"]) for frame in summary["frames"]}
    assert len(shapes) == 1  # every map has the same size (movie frames)
    assert Path(summary["frames"][0]["file"]).name == "density_00000.png"
    movie = Path(summary["movie"])
    assert movie.name == "density.gif" and movie.read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    from PIL import Image

    with Image.open(movie) as gif:
        assert gif.n_frames == len(summary["frames"])
    assert_png(summary["totals"])


def test_2d_map_figure(kh_run):
    fig = map_figure(kh_run, -1, "velocity")
    ax, colourbar = fig.axes  # the map and its colourbar
    assert ax.get_aspect() == 1.0
    (points,) = ax.collections
    run = load_run(kh_run)
    _, data, _ = read_snapshot(run.entries[-1][1])
    np.testing.assert_allclose(points.get_array(), np.linalg.norm(data["velocity"][:, :2], axis=1))
    assert "speed" in colourbar.get_ylabel()
    fig = map_figure(kh_run, 0, "velocity_y")
    np.testing.assert_allclose(fig.axes[0].collections[0].get_array(), read_snapshot(run.entries[0][1])[1]["velocity"][:, 1])


def test_3d_slice(tmp_path):
    out = tmp_path / "sedov"
    rc, _, err = run_cli("run", str(REPO / "configs" / "sedov_3d.toml"), "--out", str(out), "--quiet",
                         "--set", "scene.resolution=12", "--max-steps", "1")
    assert rc == 0, err
    summary = plot_run(out, field="pressure", snapshots="last", out=tmp_path / "plots")
    assert summary["dimension"] == 3
    (frame,) = summary["frames"]
    assert Path(frame["file"]).name.startswith("pressure_slice_")
    assert 0 < frame["particles"] < 12**3  # only the mid-z slice
    assert_png(frame["file"])


def test_cli_plot(sod_run, tmp_path):
    rc, out, err = run_cli("plot", str(sod_run), "--snapshots", "0,-1", "--out", str(tmp_path))
    assert rc == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["profiles_00000.png", "profiles_00002.png", "totals.png"]
    assert "wrote 3 files" in out
    # Default output directory: RUN_DIR/plots.
    rc, _, err = run_cli("plot", str(sod_run), "--snapshots", "last")
    assert rc == 0, err
    assert_png(sod_run / "plots" / "profiles_00002.png")


@pytest.mark.parametrize(
    "args, message",
    [
        (["--field", "vorticity"], "--field 'vorticity'"),
        (["--snapshots", "7"], "has 3 snapshots"),
        (["--snapshots", "middle"], "expected all, last, few"),
    ],
)
def test_cli_plot_bad_options(sod_run, tmp_path, args, message):
    rc, _, err = run_cli("plot", str(sod_run), "--out", str(tmp_path / "p"), *args)
    assert rc == 2 and message in err
    assert not (tmp_path / "p").exists()  # nothing written


def test_cli_plot_not_a_run_directory(tmp_path):
    rc, _, err = run_cli("plot", str(tmp_path / "missing"))
    assert rc == 2 and "does not exist" in err
    rc, _, err = run_cli("plot", str(tmp_path))
    assert rc == 2 and "no sim.pvd" in err
    with pytest.raises(PlotError):
        load_run(tmp_path)


def test_missing_matplotlib_names_the_extra(sod_run, monkeypatch):
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.setitem(sys.modules, name, None)
    with pytest.raises(MissingDependencyError, match=r"warp-sph\[plot\]"):
        plot_run(sod_run)
    rc, _, err = run_cli("plot", str(sod_run))
    assert rc == 2 and "pip install 'warp-sph[plot]'" in err


def test_movie_without_pillow_says_so(sod_run, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "PIL", None)
    rc, _, err = run_cli("plot", str(sod_run), "--movie", "--out", str(tmp_path / "p"))
    assert rc == 2 and "pillow" in err
    assert not (tmp_path / "p").exists()
