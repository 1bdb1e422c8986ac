"""`warp-sph plot`: PNGs of tiny 1D/2D/3D runs, the exact Sod solution under the 1D profiles, maps
rendered by SPH interpolation over the whole box (slices, column maps, hatched frozen walls), radial
profiles against the Sedov/Noh/Gresho/Lane-Emden solutions, the Kelvin-Helmholtz M(t), the plots
picked by scene type, --overwrite clearing old plots, the totals plot, the GIF movie and the errors
for a bad run directory, field or missing dependency."""

from __future__ import annotations

import contextlib
import io
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib", reason="matplotlib (the 'plot' extra) is not installed")

import matplotlib.image  # noqa: E402

from warp_sph.analysis.profiles import (  # noqa: E402
    gresho_azimuthal_velocity,
    gresho_pressure,
    gresho_pressure_profile,
    gresho_velocity,
    kh_mode_amplitude,
    noh_solution,
)
from warp_sph.analysis.render import render  # noqa: E402
from warp_sph.analysis.riemann import ExactRiemannSolution, RiemannState  # noqa: E402
from warp_sph.analysis.sedov import SedovSolution  # noqa: E402
from warp_sph.analysis.self_gravity import LaneEmden1  # noqa: E402
from warp_sph.cli import main  # noqa: E402
from warp_sph.config import load_config  # noqa: E402
from warp_sph import read_run  # noqa: E402
from warp_sph.io.run_directory import RunDirectory  # noqa: E402
from warp_sph.io.vtk import read_snapshot  # noqa: E402
from warp_sph.plot import (  # noqa: E402
    MissingDependencyError,
    PlotError,
    kh_mode_figure,
    load_run,
    map_figure,
    plot_run,
    profile_figure,
    radial_figure,
    radial_profiles,
)
from warp_sph.runner import domain_record  # noqa: E402
from warp_sph.scenes import build_scene  # noqa: E402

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
    assert summary["kinds"] == ["maps", "kh_mode", "totals"]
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
    assert_png(summary["kh_mode"])


def test_2d_map_is_the_sph_interpolant_over_the_whole_box(kh_run):
    fig = map_figure(kh_run, -1, "velocity")
    ax, colourbar = fig.axes  # the map and its colourbar
    (image,) = ax.get_images()
    assert list(image.get_extent()) == [0.0, 1.0, 0.0, 1.0]  # the periodic box
    run = read_run(kh_run)
    snap = run[-1]
    expected = render(snap.positions, np.linalg.norm(snap["velocity"], axis=1), snap["mass"], snap["density"],
                      snap["smoothing_length"], extent=(0, 1, 0, 1), pixels=512, kernel="quintic_spline",
                      normalise=True, periodic=(True, True), device="cpu")
    np.testing.assert_allclose(image.get_array(), expected.values, rtol=1e-12)
    assert "speed" in colourbar.get_ylabel() and "code units" in colourbar.get_ylabel()
    # Density (unnormalised): the dense strip ~2, the outer gas ~1 up to the frame's edges, which
    # the periodic images fill (without them the edge rows would hold about half the density).
    fig = map_figure(kh_run, 0, "density")
    values = np.asarray(fig.axes[0].get_images()[0].get_array())
    assert values.shape == (512, 512) and np.all(np.isfinite(values))
    np.testing.assert_allclose(values[[0, -1], :], 1.0, rtol=0.03)
    np.testing.assert_allclose(values[256, :], 2.0, rtol=0.03)
    np.testing.assert_allclose(values[:, 0], values[:, 256], rtol=0.03)
    assert "density" in fig.axes[1].get_ylabel()


def test_log_colour_scale(kh_run, tmp_path):
    from matplotlib.colors import LogNorm

    fig = map_figure(kh_run, -1, "density", log=True)
    (image,) = fig.axes[0].get_images()
    assert isinstance(image.norm, LogNorm)
    low, high = image.norm.vmin, image.norm.vmax
    assert 0.0 < low < high and low == pytest.approx(1.0, rel=0.05) and high == pytest.approx(2.0, rel=0.05)
    assert not isinstance(map_figure(kh_run, -1, "density").axes[0].get_images()[0].norm, LogNorm)
    rc, stdout, err = run_cli("plot", str(kh_run), "--log", "--out", str(tmp_path / "log"), "--pixels", "64")
    assert rc == 0, err
    assert_png(tmp_path / "log" / "density_00000.png")
    # A field with values <= 0 is refused before anything is written, naming it.
    rc, _, err = run_cli("plot", str(kh_run), "--log", "--field", "velocity_x", "--out", str(tmp_path / "bad"))
    assert rc == 2 and "--log" in err and "'velocity_x'" in err and "<= 0" in err
    assert not list((tmp_path / "bad").glob("*.png"))
    with pytest.raises(PlotError, match="log"):
        map_figure(kh_run, -1, "velocity_x", log=True)


def test_3d_slice_and_column_maps(tmp_path):
    out = tmp_path / "sedov"
    rc, _, err = run_cli("run", str(REPO / "configs" / "sedov_3d.toml"), "--out", str(out), "--quiet",
                         "--set", "scene.resolution=12", "--max-steps", "1")
    assert rc == 0, err
    summary = plot_run(out, field="pressure", snapshots="last", out=tmp_path / "plots")
    assert summary["dimension"] == 3 and summary["kinds"] == ["maps", "radial", "totals"]
    (frame,) = summary["frames"]
    assert Path(frame["file"]).name.startswith("pressure_slice_")
    assert_png(frame["file"])
    fig = map_figure(out, -1, "density")
    info = fig.warp_sph_info
    assert info["mode"] == "slice" and info["slice_z"] == 0.5 and info["extent"] == (0.0, 1.0, 0.0, 1.0)
    # The column map of the periodic box holds the box's mass.
    fig = map_figure(out, -1, "density", mode="column")
    image = fig.warp_sph_info["image"]
    px, py = image.pixel_size
    snap = read_run(out)[-1]
    assert image.values.sum() * px * py == pytest.approx(snap["mass"].sum(), rel=1e-5)
    assert "column" in fig.axes[1].get_ylabel()
    rc, _, err = run_cli("plot", str(out), "--map", "column", "--snapshots", "last", "--pixels", "64",
                         "--out", str(tmp_path / "column"))
    assert rc == 0, err
    assert "density_column_00001.png" in {p.name for p in (tmp_path / "column").iterdir()}


def test_frozen_walls_are_hatched(tmp_path):
    out = tmp_path / "rt"
    rc, _, err = run_cli("run", str(REPO / "configs" / "rayleigh_taylor.toml"), "--out", str(out), "--quiet",
                         "--set", "scene.resolution=16", "--max-steps", "1")
    assert rc == 0, err
    fig = map_figure(out, -1)
    info = fig.warp_sph_info
    snap = read_run(out)[-1]
    frozen = snap["frozen"].astype(bool)
    assert info["frozen_particles"] == frozen.sum() > 0
    ax = fig.axes[0]
    hatched = [c for c in ax.collections if c.get_gid() == "frozen"]
    assert len(hatched) == 1
    # The hatch covers the walls (beyond the gas column 0 <= y <= 1) and not the gas.
    share = info["frozen_share"]
    _, y = share.pixel_centres
    row_share = np.nanmean(share.values, axis=1)
    assert np.all(row_share[(y < snap.positions[frozen, 1].min() + 0.05) | (y > snap.positions[frozen, 1].max() - 0.05)] > 0.5)
    assert np.all(row_share[(y > 0.1) & (y < 0.9)] < 0.5)
    x0, x1, y0, y1 = info["extent"]
    assert (x0, x1) == (0.0, 0.5)  # periodic in x: the box
    assert y0 == snap.positions[:, 1].min() and y1 == snap.positions[:, 1].max()  # open in y: the particles


def test_kh_mode_amplitude_is_the_validation_metric(kh_run):
    fig = kh_mode_figure(kh_run)
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    (sph,) = [line for line in ax.get_lines() if line.get_gid() == "sph"]
    run = load_run(kh_run)
    expected = []
    for _, path in run.entries:
        positions, data, _ = read_snapshot(path)
        expected.append(kh_mode_amplitude(positions[:, :2], data["velocity"][:, 1], data["mass"] / data["density"],
                                          wavenumber=2))
    np.testing.assert_array_equal(sph.get_xdata(), run.times)
    np.testing.assert_allclose(sph.get_ydata(), expected, rtol=1e-12)
    assert sph.get_ydata()[0] == pytest.approx(0.01, rel=0.05)  # the seed v_y = 0.01 sin(4 pi x)
    (reference,) = [line for line in ax.get_lines() if line.get_gid() == "reference"]
    np.testing.assert_array_equal(reference.get_xdata(), [0.0, 0.18, 0.5, 0.8, 1.0, 1.2, 1.5])
    np.testing.assert_array_equal(reference.get_ydata(), [0.0100, 0.0081, 0.0105, 0.0269, 0.0475, 0.0798, 0.148])
    assert fig.warp_sph_info["standard_setup"]
    summary = plot_run(kh_run, snapshots="last", out=kh_run / "kh_plots")
    np.testing.assert_allclose(summary["kh_series"][1], expected, rtol=1e-12)  # every snapshot, not only "last"


# --- radial profiles -------------------------------------------------------------------------------


def synthetic_run(path: Path, config_name: str, positions, fields, time: float, overrides=()) -> Path:
    """A run directory holding one snapshot of particles placed on a profile (config: the shipped one)."""
    config = load_config(REPO / "configs" / config_name, overrides=list(overrides))
    run_dir = RunDirectory(path)
    run_dir.write_config(config.to_dict())
    run_dir.write_metadata({"scene": config.scene_type,
                            "domain": domain_record(build_scene(config).initial_conditions.domain)})
    count = len(positions)
    data = {"mass": np.full(count, 1.0 / count), "smoothing_length": np.full(count, 0.05), **fields}
    run_dir.write_snapshot(0, time, positions, data)
    return path


def lattice(n: int, lower: float, upper: float, dimension: int) -> np.ndarray:
    axis = lower + (np.arange(n) + 0.5) * (upper - lower) / n
    return np.stack(np.meshgrid(*([axis] * dimension), indexing="ij"), axis=-1).reshape(-1, dimension)


def radial_case(name: str, tmp_path: Path):
    """(run directory, {panel: exact f(r)}, time) of particles placed exactly on the scene's solution."""
    if name == "gresho":
        pos = lattice(40, 0.0, 1.0, 2)
        fields = {"velocity": gresho_velocity(pos), "pressure": gresho_pressure(pos), "density": np.ones(len(pos))}
        exact = {"azimuthal_velocity": gresho_azimuthal_velocity, "pressure": gresho_pressure_profile}
        return synthetic_run(tmp_path / name, "gresho.toml", pos, fields, 0.3), exact, 0.3
    if name == "sedov":
        t = 0.05
        solution = SedovSolution(2, 1.4, 1.0, 1.0)  # configs/sedov_2d.toml
        pos = lattice(40, 0.0, 1.0, 2)
        offset = pos - 0.5
        r = np.linalg.norm(offset, axis=1)
        rho, v, p = solution.sample(r, t)
        fields = {"velocity": v[:, None] * offset / r[:, None], "pressure": p, "density": rho}
        exact = {"density": lambda x: solution.sample(x, t)[0], "pressure": lambda x: solution.sample(x, t)[2],
                 "radial_velocity": lambda x: solution.sample(x, t)[1]}
        return synthetic_run(tmp_path / name, "sedov_2d.toml", pos, fields, t), exact, t
    if name == "noh":
        t = 0.3
        pos = lattice(40, -1.0, 1.0, 2)
        r = np.linalg.norm(pos, axis=1)
        rho, v, p = noh_solution(r, t, 2)
        fields = {"velocity": v[:, None] * pos / r[:, None], "pressure": p, "density": rho}
        exact = {key: (lambda k: lambda x: noh_solution(x, t, 2)[k])(k)
                 for k, key in enumerate(("density", "radial_velocity", "pressure"))}
        return synthetic_run(tmp_path / name, "noh_2d.toml", pos, fields, t), exact, t
    star = LaneEmden1(1.0, 1.0, 1.0)  # configs/polytrope.toml
    pos = lattice(16, -1.0, 1.0, 3)
    pos = pos[np.linalg.norm(pos, axis=1) < 1.0]
    rho = star.density(np.linalg.norm(pos, axis=1))
    fields = {"velocity": np.zeros_like(pos), "pressure": star.K * rho**2, "density": rho}
    exact = {"density": star.density, "pressure": star.pressure, "radial_velocity": np.zeros_like}
    return synthetic_run(tmp_path / name, "polytrope.toml", pos, fields, 0.5), exact, 0.5


@pytest.mark.parametrize("name", ["sedov", "noh", "gresho", "polytrope"])
def test_radial_binning_recovers_a_profile_the_particles_sit_on(name, tmp_path):
    run_dir, exact, time = radial_case(name, tmp_path)
    run = load_run(run_dir)
    data = radial_profiles(run, 0)
    assert set(data["panels"]) == set(exact) and data["time"] == time
    r = data["r"]
    for key, f in exact.items():
        panel = data["panels"][key]
        # The particles carry the solution: the panel's values are it and their L1 error is round-off.
        np.testing.assert_allclose(panel["values"], f(r), rtol=1e-6, atol=1e-6 * np.abs(f(r)).max() + 1e-12)
        assert panel["l1"] < 1e-6 * max(np.abs(f(r)).max(), 1e-12)
        # Each bin holds the mean of the solution over its particles (equal-width bins on [0, r_max]).
        edges = np.linspace(0.0, data["r_max"], len(panel["bin_r"]) + 1)
        which = np.digitize(r, edges) - 1
        for k in np.flatnonzero(panel["bin_count"]):
            np.testing.assert_allclose(panel["bin_mean"][k], np.mean(f(r[which == k])), rtol=1e-6, atol=1e-9)
        # The drawn solution is the scene's, rebuilt from config.toml.
        np.testing.assert_allclose(panel["exact"], f(panel["exact_r"]), rtol=1e-12, atol=1e-300)
    fig = radial_figure(run_dir, 0)
    for ax in fig.axes:
        assert {line.get_gid() for line in ax.get_lines()} >= {"binned", "exact"}


def test_radial_profiles_know_the_scene_parameters(tmp_path):
    # Noh: the post-shock 16 and the pre-shock (1 + t/r) of 2D; the open box's valid radius extent - t.
    run_dir, _, t = radial_case("noh", tmp_path)
    data = radial_profiles(load_run(run_dir), 0)
    density = data["panels"]["density"]
    r = density["exact_r"]
    np.testing.assert_allclose(density["exact"][r < t / 3], 16.0)
    np.testing.assert_allclose(density["exact"][r > t / 3], 1.0 + t / r[r > t / 3])
    assert data["valid_radius"] == pytest.approx(1.0 - t)
    # Sedov: the shock at xi0 (E t^2 / rho0)^(1/4), xi0 = 1.00402 for gamma = 1.4 (REFERENCES.md).
    run_dir, _, t = radial_case("sedov", tmp_path)
    density = radial_profiles(load_run(run_dir), 0)["panels"]["density"]
    shock = density["exact_r"][np.argmax(density["exact"])]
    assert shock == pytest.approx(1.00402 * t**0.5, abs=1e-3)
    assert density["exact"].max() == pytest.approx(6.0, rel=0.02)  # (gamma + 1)/(gamma - 1)


# --- warp-sph plot by scene type --------------------------------------------------------------------

SCENE_RUNS = {
    "sod.toml": (["scene.resolution=50"], {"profiles"}),
    "sedov_2d.toml": (["scene.resolution=16"], {"density", "radial"}),
    "sedov_3d.toml": (["scene.resolution=8"], {"density_slice", "radial"}),
    "noh_2d.toml": (["scene.resolution=16"], {"density", "radial"}),
    "gresho.toml": (["scene.resolution=16"], {"density", "radial"}),
    "polytrope.toml": (["scene.resolution=8"], {"density_slice", "radial"}),
    "kelvin_helmholtz.toml": (["scene.resolution=16"], {"density", "kh_mode"}),
    "rayleigh_taylor.toml": (["scene.resolution=16"], {"density"}),
    "hydrostatic_atmosphere.toml": (["scene.resolution=24"], {"density", "height"}),
    "evrard.toml": (["scene.resolution=8"], {"density_slice", "energies"}),
}


@pytest.mark.parametrize("config", sorted(SCENE_RUNS))
def test_cli_plot_picks_the_plots_by_scene(config, tmp_path):
    overrides, stems = SCENE_RUNS[config]
    out = tmp_path / "run"
    argv = ["run", str(REPO / "configs" / config), "--out", str(out), "--quiet", "--max-steps", "1"]
    for item in overrides:
        argv += ["--set", item]
    rc, _, err = run_cli(*argv)
    assert rc == 0, err
    rc, stdout, err = run_cli("plot", str(out), "--pixels", "96")
    assert rc == 0, err
    single = {"kh_mode", "energies"}  # one picture of the whole run
    expected = {"totals.png"} | {f"{stem}_{i:05d}.png" for stem in stems - single for i in (0, 1)}
    expected |= {f"{stem}.png" for stem in stems & single}
    written = {p.name for p in (out / "plots").iterdir()}
    assert written == expected
    for name in written:
        assert_png(out / "plots" / name)
    assert f"wrote {len(expected)} files" in stdout


def test_overwrite_removes_the_old_runs_plots(tmp_path):
    out = tmp_path / "run"
    args = ["run", str(REPO / "configs" / "sod.toml"), "--out", str(out), "--quiet", "--set", "scene.resolution=50",
            "--max-steps", "1"]
    assert run_cli(*args)[0] == 0
    assert run_cli("plot", str(out))[0] == 0
    assert {p.name for p in (out / "plots").iterdir()} == {"profiles_00000.png", "profiles_00001.png", "totals.png"}
    rc, _, err = run_cli(*args, "--overwrite")
    assert rc == 0, err
    assert not (out / "plots").exists()
    # Pictures go, anything else a user put there stays.
    assert run_cli("plot", str(out), "--movie")[0] == 0
    (out / "plots" / "notes.txt").write_text("keep me")
    assert run_cli(*args, "--overwrite")[0] == 0
    assert [p.name for p in (out / "plots").iterdir()] == ["notes.txt"]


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


def test_figures_take_the_run_of_read_run(kh_run):
    """The user guide's `kh_mode_figure(read_run(...))` (today: TypeError); render() gives a RenderedMap
    whose values, or np.asarray of it, are the picture."""
    from warp_sph import read_run
    from warp_sph.analysis.render import render
    from warp_sph.plot import kh_mode_figure, map_figure

    run = read_run(kh_run)
    assert kh_mode_figure(run).axes and map_figure(run, pixels=32).axes
    with pytest.raises(TypeError, match="read_run"):
        kh_mode_figure(42)
    snap = run[-1]
    rendered = render(snap.positions, snap["pressure"], snap["mass"], snap["density"], snap["smoothing_length"],
                      extent=(0, 1, 0, 1), pixels=16, normalise=True, periodic=(True, True))
    assert isinstance(rendered.values, np.ndarray) and rendered.values.shape == (16, 16)
    np.testing.assert_array_equal(np.asarray(rendered), rendered.values)
